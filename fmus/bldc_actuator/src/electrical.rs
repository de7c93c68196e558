//! The electrical step in closed form (README, "The electrical step"):
//! between events, with the commutation sector, the mode and the resistance
//! held and the inputs on lines, each phase current obeys
//! `i' = -gamma i + g(tau)` with `g` a polynomial of degree 2 in the time
//! `tau` since the start of a piece (a piece: an interval on which the
//! electrical angle stays in one sector, so that the back-EMF shapes are
//! affine in it). So `i(tau) = P(tau) + c e^(-gamma tau)`, and the energies
//! are integrals of polynomials times 1, e^(-gamma tau) and e^(-2 gamma tau).

/// A polynomial in tau, lowest coefficient first.
type Poly = [f64; 3];

/// `m_n(z) = integral_0^1 s^n e^(-z s) ds` for n = 0, 1, 2, with
/// `expm1(-z)`. Above z = 1 upwards, `m_0 = (1 - e^-z)/z`,
/// `m_n = (n m_(n-1) - e^-z)/z`; below, where that cancels, `m_2` by its
/// series sum_j (-z)^j / (j! (j + 3)) (to 1/18! < 2e-16 of it at z = 1) and
/// downwards, `m_(n-1) = (z m_n + e^-z)/n`, which does not cancel there.
fn moments(z: f64, em1: f64) -> [f64; 3] {
    let e = 1.0 + em1;
    if z < 1.0 {
        // coefficients 1 / (j! (j + 3)), j = 0..=17, by Horner
        const C: [f64; 18] = {
            let mut c = [0.0; 18];
            let mut f = 1.0; // j!
            let mut j = 0;
            while j < 18 {
                if j > 0 {
                    f *= j as f64;
                }
                c[j] = 1.0 / (f * (j as f64 + 3.0));
                j += 1;
            }
            c
        };
        let mut m2 = 0.0;
        for c in C.iter().rev() {
            m2 = m2 * -z + c;
        }
        let m1 = (z * m2 + e) / 2.0;
        let m0 = z * m1 + e;
        [m0, m1, m2]
    } else {
        let m0 = -em1 / z;
        let m1 = (m0 - e) / z;
        let m2 = (2.0 * m1 - e) / z;
        [m0, m1, m2]
    }
}

/// One phase over a piece of length `h`: the current at its end and the
/// integrals of i, i^2 and E i for a polynomial E.
pub(crate) struct Phase {
    pub i_end: f64,
    pub int_i: f64,
    pub int_i2: f64,
    pub int_ei: f64,
}

/// What the three phases share over a piece: `gamma`, the length, and the
/// moments of e^(-gamma tau) and e^(-2 gamma tau).
pub(crate) struct Piece {
    gamma: f64,
    h: f64,
    /// e^(-gamma h)
    decay: f64,
    /// integral_0^h tau^n e^(-gamma tau) d tau, n = 0, 1, 2
    m: [f64; 3],
    /// integral_0^h e^(-2 gamma tau) d tau
    m0_2: f64,
    /// integral_0^h tau^n d tau, n = 0..4
    hp: [f64; 5],
}

impl Piece {
    pub fn new(gamma: f64, h: f64) -> Piece {
        let z = gamma * h;
        let em1 = (-z).exp_m1();
        let mz = moments(z, em1);
        let (h2, h3) = (h * h, h * h * h);
        // 1 - e^(-2z) = -expm1(-z) (2 + expm1(-z))
        let m0_2 = -em1 * (2.0 + em1) / (2.0 * gamma);
        let hp = [h, h2 / 2.0, h3 / 3.0, h2 * h2 / 4.0, h2 * h3 / 5.0];
        Piece { gamma, h, decay: 1.0 + em1, m: [h * mz[0], h2 * mz[1], h3 * mz[2]], m0_2, hp }
    }

    /// The phase that starts at `i0`, driven by `g` (i' = -gamma i + g), with
    /// the back-EMF polynomial `e` for the integral of e i.
    pub fn phase(&self, i0: f64, g: &Poly, e: &Poly) -> Phase {
        let (gm, h) = (self.gamma, self.h);
        // The polynomial particular solution P: gamma P + P' = g.
        let p2 = g[2] / gm;
        let p1 = (g[1] - 2.0 * p2) / gm;
        let p0 = (g[0] - p1) / gm;
        let p = [p0, p1, p2];
        let c = i0 - p0;
        let hp = &self.hp;
        // integral of a product of two polynomials of degree 2
        let int_prod = |a: &Poly, b: &Poly| {
            let mut s = 0.0;
            for (j, aj) in a.iter().enumerate() {
                for (k, bk) in b.iter().enumerate() {
                    s += aj * bk * hp[j + k];
                }
            }
            s
        };
        let int_exp = |a: &Poly| a[0] * self.m[0] + a[1] * self.m[1] + a[2] * self.m[2];
        Phase {
            i_end: p0 + h * (p1 + h * p2) + c * self.decay,
            int_i: p0 * hp[0] + p1 * hp[1] + p2 * hp[2] + c * self.m[0],
            int_i2: int_prod(&p, &p) + 2.0 * c * int_exp(&p) + c * c * self.m0_2,
            int_ei: int_prod(e, &p) + c * int_exp(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The moments against a fine composite Simpson rule, across the switch
    /// from the series to the recurrence.
    #[test]
    fn moments_match_quadrature() {
        for &z in &[1e-9, 1e-3, 0.3, 0.999, 1.0, 1.5, 7.0, 80.0] {
            let m = moments(z, (-z).exp_m1());
            let n = 200_000;
            for (k, mk) in m.iter().enumerate() {
                let f = |s: f64| s.powi(k as i32) * (-z * s).exp();
                let hs = 1.0 / n as f64;
                let mut q = f(0.0) + f(1.0);
                for i in 1..n {
                    q += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * hs);
                }
                q *= hs / 3.0;
                assert!((mk - q).abs() < 1e-12 * q.max(1e-3), "m_{k}({z}) = {mk}, quadrature {q}");
            }
        }
    }

    /// A phase against the ODE integrated by small RK4 steps.
    #[test]
    fn phase_matches_rk4() {
        let (gamma, h, i0) = (3817.0, 7e-4, 12.0);
        let g = [5000.0, -2.0e6, 3.0e9];
        let e = [0.3, -40.0, 2.0e4];
        let ph = Piece::new(gamma, h).phase(i0, &g, &e);
        let poly = |a: &Poly, t: f64| a[0] + t * (a[1] + t * a[2]);
        // state: i, int i, int i^2, int e i
        let f = |t: f64, y: [f64; 4]| {
            let i = y[0];
            [-gamma * i + poly(&g, t), i, i * i, poly(&e, t) * i]
        };
        let n = 20_000;
        let dt = h / n as f64;
        let mut y = [i0, 0.0, 0.0, 0.0];
        for k in 0..n {
            let t = k as f64 * dt;
            let add =
                |y: [f64; 4], d: [f64; 4], s: f64| [y[0] + s * d[0], y[1] + s * d[1], y[2] + s * d[2], y[3] + s * d[3]];
            let k1 = f(t, y);
            let k2 = f(t + dt / 2.0, add(y, k1, dt / 2.0));
            let k3 = f(t + dt / 2.0, add(y, k2, dt / 2.0));
            let k4 = f(t + dt, add(y, k3, dt));
            for j in 0..4 {
                y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        let got = [ph.i_end, ph.int_i, ph.int_i2, ph.int_ei];
        for j in 0..4 {
            assert!((got[j] - y[j]).abs() < 1e-10 * y[j].abs(), "{j}: {} vs RK4 {}", got[j], y[j]);
        }
    }
}
