//! The resistive topology's step in closed form. The electrode node is
//! linear, `C v' = i(τ) - g v` with `g = 1/r_load + 1/r_leak`, and over a
//! communication step the source current is a line, `i(τ) = i0 + s τ` (its
//! value and the slope the master gave), so the step has an exact solution:
//!
//! ```text
//! v(τ) = e^{-aτ} v0 + τ φ1(-aτ) i0/C + τ² φ2(-aτ) s/C,    a = g/C,
//! φ1(w) = (e^w - 1)/w,  φ2(w) = (e^w - 1 - w)/w²
//! ```
//!
//! (the variation-of-constants formula, as in exponential integrators:
//! Hochbruck & Ostermann, Acta Numerica 19, 2010). The energies need
//! `Q = ∫ v² dτ` over the step: the load and the leak take `g_load Q` and
//! `g_leak Q`, and the source gives `∫ v i dτ = ΔC v²/2 + g Q` (multiply the
//! node's equation by v), so the ledger closes to rounding.
//!
//! `Q` is computed in one of two ways, each where it is well conditioned:
//! - `z = a h` up to [`Z_CLOSED`]: the step is cut into pieces with
//!   `a h_piece <= Z_PIECE`, v is evaluated exactly at each piece's five
//!   Gauss-Legendre nodes, and `Q` is their quadrature, exact for a `v²` of
//!   degree 9 in τ; v's exponential adds terms a factor `z_piece` smaller
//!   per degree. Three nodes are not enough: a fast-rising current gives v a
//!   cubic term of 1 % at the bundled load, and `Q` was off by 2e-7. Against
//!   a fine RK4 integration (the tests) `Q` agrees within 1e-12 on either
//!   side of `Z_CLOSED`, and within 4e-15 at the bundled load.
//!   φ1, φ2 and the exponential come from one Taylor series, exact to
//!   rounding for `|w| <= Z_PIECE`, where the formulas above would cancel.
//! - beyond it (a load that drains c_p within a fraction of the step), the
//!   solution's own form `v = α + βτ + D e^{-aτ}` integrates exactly; its
//!   terms no longer cancel there.

/// Largest `a h` of a quadrature piece.
const Z_PIECE: f64 = 0.25;
/// Above this `a h`, `Q` in closed form (at most `Z_CLOSED / Z_PIECE` pieces below).
const Z_CLOSED: f64 = 8.0;
/// Terms of the series of φ2: the first left out, `0.25^15 / 17!`, is below 1e-23.
const TERMS: usize = 15;
/// `1 / (k + 2)!`, the coefficients of φ2's series.
const INV_FACT2: [f64; TERMS] = {
    let mut c = [0.0; TERMS];
    let mut f = 2.0;
    let mut k = 0;
    while k < TERMS {
        c[k] = 1.0 / f;
        f *= (k + 3) as f64;
        k += 1;
    }
    c
};
/// Gauss-Legendre nodes on [0, 1] (exact for polynomials of degree 9) and weights.
const GL_NODES: [f64; 5] = [
    0.5 - 0.453_089_922_969_332,
    0.5 - 0.269_234_655_052_841_6,
    0.5,
    0.5 + 0.269_234_655_052_841_6,
    0.5 + 0.453_089_922_969_332,
];
const GL_WEIGHTS: [f64; 5] = [
    0.118_463_442_528_094_5,
    0.239_314_335_249_683_2,
    0.284_444_444_444_444_4,
    0.239_314_335_249_683_2,
    0.118_463_442_528_094_5,
];

/// The end of a step: the voltage, and the integral of its square.
#[derive(Debug, Clone, Copy)]
pub struct RcStep {
    pub v: f64,
    /// `∫ v² dτ` over the step [V² s].
    pub v_squared: f64,
}

/// `v(τ) = e v_start + p1 i_start / C + p2 s / C` at one point of a piece.
#[derive(Clone, Copy)]
struct Propagator {
    e: f64,
    p1: f64,
    p2: f64,
}

impl Propagator {
    /// At `τ` into a piece, with `a τ <= Z_PIECE`.
    fn at(a: f64, tau: f64) -> Self {
        let w = -a * tau;
        let phi2 = INV_FACT2.iter().rev().fold(0.0, |acc, c| acc * w + c);
        let phi1 = 1.0 + w * phi2;
        Propagator { e: 1.0 + w * phi1, p1: tau * phi1, p2: tau * tau * phi2 }
    }
    fn apply(&self, v: f64, i_over_c: f64, s_over_c: f64) -> f64 {
        self.e * v + self.p1 * i_over_c + self.p2 * s_over_c
    }
}

/// One step of `C v' = i0 + s τ - g v` from `v0` over `h`.
pub fn step(c: f64, g: f64, v0: f64, i0: f64, s: f64, h: f64) -> RcStep {
    let a = g / c;
    let z = a * h;
    if z > Z_CLOSED {
        return closed_form(c, g, v0, i0, s, h);
    }
    let pieces = (z / Z_PIECE).ceil().max(1.0);
    let hp = h / pieces;
    let nodes = GL_NODES.map(|u| Propagator::at(a, u * hp));
    let end = Propagator::at(a, hp);
    let s_over_c = s / c;
    let (mut v, mut q) = (v0, 0.0);
    for k in 0..pieces as usize {
        let i_over_c = (i0 + s * (k as f64 * hp)) / c;
        let sum: f64 = nodes.iter().zip(GL_WEIGHTS).map(|(p, w)| w * p.apply(v, i_over_c, s_over_c).powi(2)).sum();
        q += hp * sum;
        v = end.apply(v, i_over_c, s_over_c);
    }
    RcStep { v, v_squared: q }
}

/// `v = α + βτ + D e^{-aτ}`, integrated term by term (for `a h > Z_CLOSED`).
fn closed_form(c: f64, g: f64, v0: f64, i0: f64, s: f64, h: f64) -> RcStep {
    let a = g / c;
    let beta = s / g;
    let alpha = (i0 - c * beta) / g;
    let d = v0 - alpha;
    let e1 = (-a * h).exp();
    // ∫ e^{-aτ}, ∫ τ e^{-aτ}, ∫ e^{-2aτ} over [0, h].
    let i0_a = (1.0 - e1) / a;
    let i1_a = (1.0 - e1 * (1.0 + a * h)) / (a * a);
    let i0_2a = (1.0 - e1 * e1) / (2.0 * a);
    let poly = alpha * alpha * h + alpha * beta * h * h + beta * beta * h * h * h / 3.0;
    RcStep { v: alpha + beta * h + d * e1, v_squared: poly + 2.0 * d * (alpha * i0_a + beta * i1_a) + d * d * i0_2a }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// v and ∫v² by classical RK4 on the node's ODE with many small steps:
    /// numerics that share nothing with the closed form.
    fn rk4(c: f64, g: f64, v0: f64, i0: f64, s: f64, h: f64, n: usize) -> (f64, f64) {
        let f = |t: f64, y: [f64; 2]| [(i0 + s * t - g * y[0]) / c, y[0] * y[0]];
        let dt = h / n as f64;
        let mut y = [v0, 0.0];
        for k in 0..n {
            let t = k as f64 * dt;
            let add = |y: [f64; 2], d: [f64; 2], w: f64| [y[0] + w * d[0], y[1] + w * d[1]];
            let k1 = f(t, y);
            let k2 = f(t + dt / 2.0, add(y, k1, dt / 2.0));
            let k3 = f(t + dt / 2.0, add(y, k2, dt / 2.0));
            let k4 = f(t + dt, add(y, k3, dt));
            for j in 0..2 {
                y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        (y[0], y[1])
    }

    /// Across the regimes: one piece (the bundled load), several pieces, the
    /// closed form either side of its threshold, a nearly open circuit, a
    /// falling current and a charged start.
    #[test]
    fn the_step_matches_a_fine_rk4_integration() {
        let c = 20e-9;
        let h = 1e-4;
        for (r, v0, i0, s) in [
            (122e3, 0.0, 1e-5, 0.3),
            (122e3, 1.7, -4e-5, -0.6),
            (1e12, 0.5, 2e-5, 0.1),
            (5e3, 0.2, 1e-5, 0.3),
            (640.0, -0.8, 3e-5, -0.2),
            (610.0, -0.8, 3e-5, -0.2),
            (50.0, 2.0, 1e-4, 1.0),
        ] {
            let g = 1.0 / r;
            let z = g / c * h;
            let n = ((z * 400.0) as usize).max(4000);
            let (v_ref, q_ref) = rk4(c, g, v0, i0, s, h, n);
            let got = step(c, g, v0, i0, s, h);
            let v_scale = v0.abs().max(i0.abs() / g.max(c / h));
            let q_scale = q_ref.abs().max(1e-30);
            println!(
                "R = {r:e} Ohm (a h = {z:.3}): v {:.3e} of scale, Q {:.3e} relative",
                (got.v - v_ref).abs() / v_scale,
                (got.v_squared - q_ref).abs() / q_scale
            );
            assert!((got.v - v_ref).abs() < 1e-13 * v_scale, "R = {r}: v = {} against {v_ref}", got.v);
            assert!((got.v_squared - q_ref).abs() < 1e-11 * q_scale, "R = {r}: Q = {} against {q_ref}", got.v_squared);
        }
    }

    /// The series gives e^w, φ1 and φ2 to rounding where they are used.
    #[test]
    fn the_series_match_the_exponential() {
        for w in [-0.25, -0.1, -1e-3, -1e-9, 0.0] {
            let p = Propagator::at(-w, 1.0);
            assert!((p.e - f64::exp(w)).abs() < 2e-16, "e^{w}");
            if w.abs() > 1e-2 {
                assert!((p.p1 - f64::exp_m1(w) / w).abs() < 1e-15, "phi1({w})");
                assert!((p.p2 - (f64::exp_m1(w) - w) / (w * w)).abs() < 1e-13, "phi2({w})");
            } else {
                assert!((p.p1 - 1.0).abs() <= w.abs() / 2.0 + 1e-16 && (p.p2 - 0.5).abs() <= w.abs() / 6.0 + 1e-16);
            }
        }
    }
}
