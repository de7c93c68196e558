//! ISO 2631-1:1997 frequency weighting Wd (horizontal whole-body vibration),
//! for the SEAT factor. Wd is the product of a band-limiting high-pass
//! (f1 = 0.4 Hz) and low-pass (f2 = 100 Hz), both second-order Butterworth
//! (Q = 1/sqrt 2), and the acceleration-velocity transition
//! H_t(s) = (s + w3) w4^2 / (w3 (s^2 + s w4/Q4 + w4^2)) with f3 = f4 = 2 Hz,
//! Q4 = 0.63 (Wd has no upward step). Each section is discretised by the
//! bilinear transform, prewarped at its own corner frequency.

use num_complex::Complex64;
use std::f64::consts::{PI, SQRT_2};

const F1: f64 = 0.4;
const F2: f64 = 100.0;
const F3: f64 = 2.0;
const F4: f64 = 2.0;
const Q4: f64 = 0.63;

/// |Wd(j 2 pi f)| of the continuous filter.
pub fn wd_magnitude(f: f64) -> f64 {
    let s = Complex64::new(0.0, 2.0 * PI * f);
    let (w1, w2, w3, w4) = (2.0 * PI * F1, 2.0 * PI * F2, 2.0 * PI * F3, 2.0 * PI * F4);
    let q1 = 1.0 / SQRT_2;
    // The denominator s^2 + s w/q + w^2 of a second-order section.
    let second_order = |w: f64, q: f64| s * s + s * (w / q) + w * w;
    let hh = s * s / second_order(w1, q1);
    let hl = w2 * w2 / second_order(w2, q1);
    let ht = (s + w3) * (w4 * w4 / w3) / second_order(w4, Q4);
    (hh * hl * ht).norm()
}

/// A biquad b0 + b1 z^-1 + b2 z^-2 over 1 + a1 z^-1 + a2 z^-2 (direct form II transposed).
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// Bilinear transform of (n2 s^2 + n1 s + n0) / (s^2 + d1 s + d0), prewarped at `f0`.
    fn bilinear(n: [f64; 3], d: [f64; 2], f0: f64, dt: f64) -> Biquad {
        let w0 = 2.0 * PI * f0;
        let k = w0 / (w0 * dt / 2.0).tan();
        let (n2, n1, n0) = (n[0], n[1], n[2]);
        let (d1, d0) = (d[0], d[1]);
        let a0 = k * k + d1 * k + d0;
        Biquad {
            b: [(n2 * k * k + n1 * k + n0) / a0, (2.0 * n0 - 2.0 * n2 * k * k) / a0, (n2 * k * k - n1 * k + n0) / a0],
            a: [(2.0 * d0 - 2.0 * k * k) / a0, (k * k - d1 * k + d0) / a0],
        }
    }

    fn filter(&self, x: &[f64]) -> Vec<f64> {
        let (mut z1, mut z2) = (0.0, 0.0);
        x.iter()
            .map(|&xi| {
                let y = self.b[0] * xi + z1;
                z1 = self.b[1] * xi - self.a[0] * y + z2;
                z2 = self.b[2] * xi - self.a[1] * y;
                y
            })
            .collect()
    }
}

/// The Wd-weighted signal of `x`, sampled uniformly at `dt`.
pub fn wd_filter(x: &[f64], dt: f64) -> Vec<f64> {
    let (w1, w2, w3, w4) = (2.0 * PI * F1, 2.0 * PI * F2, 2.0 * PI * F3, 2.0 * PI * F4);
    let q1 = 1.0 / SQRT_2;
    let high = Biquad::bilinear([1.0, 0.0, 0.0], [w1 / q1, w1 * w1], F1, dt);
    let low = Biquad::bilinear([0.0, 0.0, w2 * w2], [w2 / q1, w2 * w2], F2.min(0.45 / dt), dt);
    let transition = Biquad::bilinear([0.0, w4 * w4 / w3, w4 * w4], [w4 / Q4, w4 * w4], F4, dt);
    transition.filter(&low.filter(&high.filter(x)))
}

/// RMS of the Wd-weighted signal, after `settle` seconds (the filters' start-up).
pub fn wd_rms(x: &[f64], dt: f64, settle: f64) -> f64 {
    let y = wd_filter(x, dt);
    let skip = ((settle / dt) as usize).min(y.len().saturating_sub(1));
    let tail = &y[skip..];
    (tail.iter().map(|v| v * v).sum::<f64>() / tail.len().max(1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuous_wd_has_the_closed_form_values() {
        // At f3 = f4 = 2 Hz the transition's gain is sqrt(2) Q4 (ISO 2631-1
        // Table 3 gives 0.890 for Wd at 2 Hz); the band-limiting filters
        // contribute almost nothing there.
        assert!((wd_magnitude(2.0) - SQRT_2 * Q4).abs() < 2e-3, "{}", wd_magnitude(2.0));
        assert!((wd_magnitude(2.0) - 0.890).abs() < 2e-3);
        // Above the transition Wd falls as 1/f: Table 3 gives 0.512 at 4 Hz,
        // 0.253 at 8 Hz, 0.125 at 16 Hz.
        for (f, table) in [(4.0, 0.512), (8.0, 0.253), (16.0, 0.125), (1.0, 1.011), (0.5, 0.853)] {
            let w = wd_magnitude(f);
            assert!((w - table).abs() / table < 0.01, "Wd({f} Hz) = {w}, table {table}");
        }
    }

    #[test]
    fn discrete_filter_follows_the_continuous_one() {
        let dt = 1e-3;
        for f in [0.5, 1.0, 2.0, 4.0, 8.0, 12.5, 20.0] {
            let n = (40.0 / dt) as usize;
            let x: Vec<f64> = (0..n).map(|i| (2.0 * PI * f * i as f64 * dt).sin()).collect();
            let gain = wd_rms(&x, dt, 20.0) / (1.0 / SQRT_2);
            assert!((gain - wd_magnitude(f)).abs() / wd_magnitude(f) < 0.01, "f = {f}: {gain} vs {}", wd_magnitude(f));
        }
    }
}
