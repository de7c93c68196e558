//! Pieces shared by both integrators: tolerance weights and the error norm,
//! the starting step size, the step-size controller and the clipping of the
//! last step onto `t_end`.

use super::{OdeSystem, Tolerances};

/// Safety factor of the step-size controller (Hairer, Norsett & Wanner,
/// *Solving ODEs I*, II.4, eq. (4.13)).
pub(super) const SAFETY: f64 = 0.9;

/// Smallest ratio new/old step of the controller.
pub(super) const FAC_MIN: f64 = 0.2;

/// `Tolerances` made safe to divide by: a NaN or negative tolerance is
/// replaced by zero, the relative one is kept above round-off, and a missing or
/// non-positive `max_step` means "no limit".
pub(super) fn sanitize(tol: Tolerances) -> Tolerances {
    let rel = if tol.rel.is_finite() && tol.rel > 0.0 { tol.rel.max(1e-15) } else { 1e-15 };
    let abs = if tol.abs.is_finite() && tol.abs > 0.0 { tol.abs } else { 0.0 };
    let max_step = if tol.max_step > 0.0 { tol.max_step } else { f64::INFINITY };
    Tolerances { rel, abs, max_step }
}

/// The scale of state `i`: `abs + rel * max(|a|, |b|)`, never zero (a state and
/// tolerance both at zero would divide 0 by 0).
#[inline]
pub(super) fn scale(tol: &Tolerances, a: f64, b: f64) -> f64 {
    (tol.abs + tol.rel * a.abs().max(b.abs())).max(f64::MIN_POSITIVE)
}

/// RMS over states of `e_i / scale(a_i, b_i)`; 0 for a system without states.
/// NaN or infinite entries give a non-finite result, which callers treat as a
/// failed step.
pub(super) fn rms_norm(tol: &Tolerances, e: &[f64], a: &[f64], b: &[f64]) -> f64 {
    if e.is_empty() {
        return 0.0;
    }
    let mut sum = 0.0;
    for ((e, a), b) in e.iter().zip(&a[..e.len()]).zip(&b[..e.len()]) {
        let r = e / scale(tol, *a, *b);
        sum += r * r;
    }
    (sum / e.len() as f64).sqrt()
}

/// [`rms_norm`] with a tolerance per state: `tols[i]` is state i's
/// (relative, absolute) pair, sanitized as [`sanitize`] does.
pub(super) fn rms_norm_per_state(tols: &[(f64, f64)], e: &[f64], a: &[f64], b: &[f64]) -> f64 {
    if e.is_empty() {
        return 0.0;
    }
    let mut sum = 0.0;
    for (((e, a), b), &(rel, abs)) in e.iter().zip(&a[..e.len()]).zip(&b[..e.len()]).zip(&tols[..e.len()]) {
        let r = e / (abs + rel * a.abs().max(b.abs())).max(f64::MIN_POSITIVE);
        sum += r * r;
    }
    (sum / e.len() as f64).sqrt()
}

pub(super) fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|v| v.is_finite())
}

/// The smallest step allowed at `t`: below about 1e-14 |t| the time increment
/// is lost in the rounding of `t + h` (the spacing of doubles is 2.2e-16 |t|), so
/// a step-size sequence that falls there cannot make progress. At t = 0 any
/// positive step is representable, hence only a tiny absolute floor.
pub(super) fn h_min(t: f64) -> f64 {
    (1e-14 * t.abs()).max(1e-300)
}

/// The starting step size of Hairer, Norsett & Wanner, *Solving ODEs I*,
/// section II.4 ("Starting step size"), as in their code DOPRI5 (`HINIT`):
/// a first guess from |x|/|f|, one explicit Euler step to estimate the second
/// derivative, and `h = (0.01 / max(|f'|, |f|))^(1/order)`, at most 100 times the
/// first guess. The remaining interval and `max_step` bound the step *before*
/// the Euler probe, so `rhs` is never evaluated beyond `t_end`.
#[allow(clippy::too_many_arguments)]
pub(super) fn initial_step(
    sys: &mut dyn OdeSystem,
    tol: &Tolerances,
    order: i32,
    t: f64,
    t_end: f64,
    x: &[f64],
    f0: &[f64],
    x1: &mut [f64],
    f1: &mut [f64],
) -> f64 {
    let h_cap = (t_end - t).min(tol.max_step);
    let n = x.len();
    if n == 0 {
        // Nothing to integrate: any step is exact; only events need the steps.
        return h_cap;
    }
    let (mut dnf, mut dny) = (0.0, 0.0);
    for i in 0..n {
        let sk = scale(tol, x[i], x[i]);
        dnf += (f0[i] / sk).powi(2);
        dny += (x[i] / sk).powi(2);
    }
    dnf /= n as f64;
    dny /= n as f64;
    let mut h = if dnf <= 1e-10 || dny <= 1e-10 { 1e-6 } else { (dny / dnf).sqrt() * 0.01 };
    if !h.is_finite() {
        h = 1e-6;
    }
    h = h.min(h_cap);
    for i in 0..n {
        x1[i] = x[i] + h * f0[i];
    }
    sys.rhs((t + h).min(t_end), x1, f1);
    let mut der2 = 0.0;
    for i in 0..n {
        let sk = scale(tol, x[i], x[i]);
        der2 += ((f1[i] - f0[i]) / sk).powi(2);
    }
    let der2 = (der2 / n as f64).sqrt() / h;
    let der12 = der2.max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 || !der12.is_finite() {
        // No usable derivative information (f' = 0, or NaN from the probe,
        // which the first real step will then report).
        (1e-6f64).max(h * 1e-3)
    } else {
        (0.01 / der12).powf(1.0 / order as f64)
    };
    (100.0 * h).min(h1).min(h_cap)
}

/// The step actually taken from `t` towards `t_end` with the hint `hint`.
pub(super) struct Plan {
    /// Step size.
    pub h: f64,
    /// End of the step; exactly `t_end` on the last step (not `t + h`, which
    /// may differ in the last bit).
    pub t_new: f64,
    /// The step was shortened (or stretched by < 1%) to land on `t_end`.
    pub last: bool,
    /// The step the controller asked for (hint bounded by `max_step`).
    pub h_wanted: f64,
}

pub(super) fn plan(t: f64, t_end: f64, hint: f64, max_step: f64) -> Plan {
    let h_wanted = hint.min(max_step);
    let remaining = t_end - t;
    if remaining <= h_wanted {
        return Plan { h: remaining, t_new: t_end, last: true, h_wanted };
    }
    if remaining < 1.01 * h_wanted {
        // Stretching the step a little avoids a sliver of a last step
        // (Hairer's codes do the same), but not beyond max_step (then two
        // equal steps instead), except by rounding: communication points
        // computed as k * dt are an ulp or so off a multiple of max_step = dt.
        if remaining <= max_step * (1.0 + 1e-10) {
            return Plan { h: remaining, t_new: t_end, last: true, h_wanted };
        }
        let h = 0.5 * remaining;
        return Plan { h, t_new: t + h, last: false, h_wanted };
    }
    Plan { h: h_wanted, t_new: t + h_wanted, last: false, h_wanted }
}

/// The next step size after an accepted step `p` with error norm `err`
/// (<= 1), for a local error of order `q` (error ~ h^q):
/// `h * clamp(SAFETY * err^(-1/q), FAC_MIN, fac_max)`, no larger than `h` right
/// after a rejection (Hairer et al. I, II.4), nor than `max_step`. When the
/// step was cut to land on `t_end`, the cut is no sign of difficulty: the
/// growth limit is not applied to the step the controller had wanted, so one
/// short last step does not make the next `advance` start small.
///
/// The result is a clamp of the free step `g = h SAFETY err^(-1/q)` (the
/// limits are min/max of g with constants), so it equals its value for an
/// infinite g, `h_max`, whenever g >= h_max, i.e. err <= (SAFETY h / h_max)^q:
/// then the root (a libm `pow`, about 120 instructions) is not taken. Under a
/// step cap that is most steps (power_electronics: 2e-5 s; the factor only
/// needs to reach 1).
pub(super) fn after_accept(p: &Plan, err: f64, q: i32, fac_max: f64, after_reject: bool, max_step: f64) -> f64 {
    let h = p.h;
    let limited = |g: f64| {
        let mut h_new = g.clamp(h * FAC_MIN, h * fac_max);
        if after_reject {
            h_new = h_new.min(h);
        }
        if p.last && h < p.h_wanted {
            h_new = h_new.max(p.h_wanted.min(g));
        }
        h_new.min(max_step)
    };
    let h_max = limited(f64::INFINITY);
    if err <= (SAFETY * h / h_max).powi(q) {
        return h_max;
    }
    limited(h * (SAFETY * err.powf(-1.0 / q as f64)))
}

/// The retry step size after a step rejected with error norm `err` (> 1).
pub(super) fn after_reject(h: f64, err: f64, q: i32) -> f64 {
    h * (SAFETY * err.powf(-1.0 / q as f64)).clamp(FAC_MIN, 1.0)
}
