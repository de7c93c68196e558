//! The vocabulary of effects (MEASURED_DATA.md): each names parameters of one
//! unit that are zero/off in the nominal model, with the bounds the fit
//! searches, and the signature looked for in the residual (with the signal
//! analysis it uses: correlation, rates, single DFT bins, the spectrum).
//!
//! `cogging_torque` fits `t_cog` with `cog_order` kept at the unit's value
//! (an integer: the number of slots is known from the motor's design).

use super::fit::Dim;

/// A fitted parameter of an effect.
#[derive(Debug, Clone, Copy)]
pub struct Param {
    pub name: &'static str,
    pub dim: Dim,
}

/// An effect of a unit (by model identifier), or of the measurement layer.
#[derive(Debug, Clone)]
pub struct Effect {
    pub name: &'static str,
    pub unit: &'static str,
    pub params: Vec<Param>,
    /// Boolean switches set to true with the effect (no fitted value).
    pub switches: Vec<&'static str>,
}

const fn p(name: &'static str, lo: f64, hi: f64, log: bool) -> Param {
    Param { name, dim: Dim { lo, hi, log } }
}

/// The FMU effects (the sensor effects are in [`SENSOR_EFFECTS`]).
pub fn unit_effects() -> Vec<Effect> {
    let e = |name, unit, params: Vec<Param>| Effect { name, unit, params, switches: vec![] };
    vec![
        e("strut_friction", "suspension", vec![p("f_coulomb", 1.0, 5e3, true)]),
        e("bump_stop", "suspension", vec![p("bump_gap", 0.005, 0.15, false), p("k_bump", 1e3, 1e7, true)]),
        e("asymmetric_damping", "suspension", vec![p("damper_asymmetry", 0.2, 5.0, true)]),
        Effect { name: "tire_liftoff", unit: "suspension", params: vec![], switches: vec!["tire_liftoff"] },
        e("quadratic_damping", "piezo_beam", vec![p("c_quad", 1e-6, 10.0, true)]),
        e("cubic_stiffness", "piezo_beam", vec![p("k_cubic", 1e3, 1e13, true)]),
        e("leakage_resistance", "power_electronics", vec![p("r_leak", 1e3, 1e9, true)]),
        e("diode_drop", "power_electronics", vec![p("v_f", 0.01, 2.0, true)]),
        e("seat_friction", "seat", vec![p("mu_s", 1e-3, 0.5, true)]),
        e("cogging_torque", "bldc_actuator", vec![p("t_cog", 1e-4, 1.0, true)]),
        e("backlash", "bldc_actuator", vec![p("backlash", 1e-5, 0.02, true)]),
    ]
}

/// The measurement layer's effects, per channel: y = gain * y_sim(t - tau) + offset.
pub const SENSOR_EFFECTS: [&str; 3] = ["sensor_delay", "sensor_gain", "sensor_offset"];

/// The largest sensor delay searched, as a fraction of the record.
pub const MAX_DELAY_FRACTION: f64 = 0.05;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Correlation coefficient of two equally long signals.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let ma = a.iter().sum::<f64>() / a.len() as f64;
    let mb = b.iter().sum::<f64>() / b.len() as f64;
    let a: Vec<f64> = a.iter().map(|x| x - ma).collect();
    let b: Vec<f64> = b.iter().map(|x| x - mb).collect();
    let d = (dot(&a, &a) * dot(&b, &b)).sqrt();
    if d > 0.0 { dot(&a, &b) / d } else { 0.0 }
}

/// Central-difference derivative on (possibly non-uniform) times.
pub fn derivative(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = y.len();
    (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            if b > a { (y[b] - y[a]) / (t[b] - t[a]) } else { 0.0 }
        })
        .collect()
}

/// Amplitude of `y` at frequency `f` (a single DFT bin on uniform-ish samples).
fn amplitude_at(t: &[f64], y: &[f64], f: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f;
    let (c, s) = t.iter().zip(y).fold((0.0, 0.0), |(c, s), (&t, &y)| (c + y * (w * t).cos(), s + y * (w * t).sin()));
    2.0 * (c * c + s * s).sqrt() / y.len() as f64
}

/// The dominant frequency of `y` (scan of single bins up to a quarter of the
/// sampling rate, resolution 1/(4 T)).
pub fn dominant_frequency(t: &[f64], y: &[f64]) -> f64 {
    let span = t[t.len() - 1] - t[0];
    let fs = (t.len() - 1) as f64 / span;
    let df = 0.25 / span;
    let m = y.iter().sum::<f64>() / y.len() as f64;
    let y: Vec<f64> = y.iter().map(|v| v - m).collect();
    let step = (t.len() / 2000).max(1);
    let (ts, ys): (Vec<f64>, Vec<f64>) = t.iter().zip(&y).step_by(step).map(|(a, b)| (*a, *b)).unzip();
    let (mut best, mut fbest) = (0.0, df);
    let mut f = df;
    while f < 0.25 * fs / step as f64 && f < 2000.0 {
        let a = amplitude_at(&ts, &ys, f);
        if a > best {
            best = a;
            fbest = f;
        }
        f += df;
    }
    fbest
}

/// One-sided amplitude spectrum of `y` sampled at `at` (resampled onto a
/// uniform grid of the same number of points, mean removed, Hann window,
/// amplitude-corrected so a sine of amplitude A shows as A).
pub fn spectrum(at: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = at.len();
    if n < 8 {
        return vec![];
    }
    let dt = (at[n - 1] - at[0]) / (n - 1) as f64;
    let grid: Vec<f64> = (0..n).map(|k| at[0] + dt * k as f64).collect();
    let u = super::error::sample(at, y, &grid);
    let mean = u.iter().sum::<f64>() / n as f64;
    let w: Vec<f64> = (0..n).map(|k| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / (n - 1) as f64).cos()).collect();
    let sw: f64 = w.iter().sum();
    let mut buf: Vec<rustfft::num_complex::Complex<f64>> = u.iter().zip(&w).map(|(x, w)| rustfft::num_complex::Complex::new((x - mean) * w, 0.0)).collect();
    rustfft::FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    (1..n / 2).map(|k| (k as f64 / (n as f64 * dt), 2.0 * buf[k].norm() / sw)).collect()
}

/// The evidence for an effect in the residual of one channel (text and a
/// score in [0, 1]; informative: the selection is by the fits and AIC).
pub fn evidence(effect: &str, t: &[f64], meas: &[f64], sim: &[f64]) -> (String, f64) {
    let r: Vec<f64> = meas.iter().zip(sim).map(|(m, s)| m - s).collect();
    let rr = dot(&r, &r).sqrt().max(1e-300);
    match effect {
        "sensor_offset" => {
            let m = r.iter().sum::<f64>() / r.len() as f64;
            let score = (m.abs() * (r.len() as f64).sqrt() / rr).min(1.0);
            (format!("residual mean {m:.3e} is {:.0} % of its rms", 100.0 * score), score)
        }
        "sensor_gain" => {
            let c = correlation(&r, sim).abs();
            (format!("residual correlates with the simulated signal (|rho| = {c:.2})"), c)
        }
        "sensor_delay" => {
            let c = correlation(&r, &derivative(t, sim)).abs();
            (format!("residual correlates with the simulated signal's rate, a phase lag (|rho| = {c:.2})"), c)
        }
        "diode_drop" => {
            let sg: Vec<f64> = sim.iter().map(|v| v.signum()).collect();
            let c = correlation(&r, &sg).abs();
            let m = r.iter().sum::<f64>() / r.len() as f64;
            let share = (m.abs() * (r.len() as f64).sqrt() / rr).min(1.0);
            (format!("residual switches with the signal's polarity (|rho| = {c:.2}) and holds a steady deficit ({:.0} % of its rms is its mean): a threshold", 100.0 * share), c.max(share))
        }
        "leakage_resistance" | "quadratic_damping" => {
            let a: Vec<f64> = r.iter().map(|x| x.abs()).collect();
            let b: Vec<f64> = sim.iter().map(|x| x.abs()).collect();
            let c = correlation(&a, &b).max(0.0);
            (format!("residual grows with the signal's amplitude (|rho| of the magnitudes = {c:.2}): a loss that depends on amplitude"), c)
        }
        "backlash" => {
            // A dead zone: the residual's energy where the measurement sits
            // at zero (within a twentieth of its spread), against the time.
            let m = meas.iter().sum::<f64>() / meas.len() as f64;
            let spread = (meas.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / meas.len() as f64).sqrt();
            let dead: Vec<bool> = meas.iter().map(|x| x.abs() < 0.05 * spread).collect();
            let time_share = dead.iter().filter(|d| **d).count() as f64 / r.len() as f64;
            let energy_share = r.iter().zip(&dead).filter(|(_, d)| **d).map(|(x, _)| x * x).sum::<f64>() / (rr * rr);
            let ratio = energy_share / time_share.max(1e-12);
            (
                format!("{:.0} % of the residual's energy lies where the measurement sits at zero ({:.0} % of the time): a dead zone", 100.0 * energy_share, 100.0 * time_share),
                if time_share > 0.0 { ((ratio - 1.0) / (ratio + 1.0)).max(0.0) } else { 0.0 },
            )
        }
        "cogging_torque" => {
            let f0 = dominant_frequency(t, meas);
            let span = t[t.len() - 1] - t[0];
            let fs = (t.len() - 1) as f64 / span;
            // The residual's energy above 5 f0 against the measured signal's.
            let high = |y: &[f64]| -> f64 {
                let s = spectrum(t, y);
                let total: f64 = s.iter().map(|(_, a)| a * a).sum();
                s.iter().filter(|(f, _)| *f > 5.0 * f0).map(|(_, a)| a * a).sum::<f64>() / total.max(1e-300)
            };
            let (hr, hm) = (high(&r), high(meas));
            (format!("{:.0} % of the residual's spectrum lies above 5 f0 = {:.1} Hz (the measured signal's: {:.0} %; sampled at {fs:.0} Hz): a ripple faster than the motion", 100.0 * hr, 5.0 * f0, 100.0 * hm), (hr - hm).max(0.0))
        }
        "strut_friction" | "seat_friction" => {
            let sg: Vec<f64> = derivative(t, sim).iter().map(|v| v.signum()).collect();
            let c = correlation(&r, &sg).abs();
            (format!("residual correlates with the sign of the rate of motion, switching at zero velocity (|rho| = {c:.2})"), c)
        }
        "cubic_stiffness" => {
            let f0 = dominant_frequency(t, meas);
            let a1 = amplitude_at(t, &r, f0);
            let a3 = amplitude_at(t, &r, 3.0 * f0);
            let a2 = amplitude_at(t, &r, 2.0 * f0);
            let base = amplitude_at(t, meas, f0).max(1e-300);
            let score = ((a1 + a3) / (base + a1 + a3)).min(1.0);
            (format!("residual at the drive f0 = {f0:.1} Hz: {a1:.2e} (measured {base:.2e}); 3rd harmonic {a3:.2e}, 2nd {a2:.2e} (odd harmonics: a symmetric nonlinearity)"), score)
        }
        "bump_stop" | "tire_liftoff" | "asymmetric_damping" => {
            let pos: f64 = r.iter().zip(sim).filter(|(_, s)| **s > 0.0).map(|(r, _)| r * r).sum();
            let neg: f64 = r.iter().zip(sim).filter(|(_, s)| **s <= 0.0).map(|(r, _)| r * r).sum();
            let score = ((pos - neg).abs() / (pos + neg).max(1e-300)).min(1.0);
            (format!("residual energy where the signal is above/below zero: {:.0} % / {:.0} % (asymmetry, a stop or lift-off)", 100.0 * pos / (pos + neg).max(1e-300), 100.0 * neg / (pos + neg).max(1e-300)), score)
        }
        _ => ("by the fit alone".to_string(), 0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::spectrum;

    #[test]
    fn a_sine_shows_its_amplitude_at_its_frequency() {
        let at: Vec<f64> = (0..2000).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = at.iter().map(|t| 0.7 * (2.0 * std::f64::consts::PI * 50.0 * t).sin() + 3.0).collect();
        let s = spectrum(&at, &y);
        let (f, a) = s.iter().copied().fold((0.0, 0.0), |b, p| if p.1 > b.1 { p } else { b });
        assert!((f - 50.0).abs() <= 0.5, "peak at {f} Hz");
        assert!((a / 0.7 - 1.0).abs() < 0.02, "amplitude {a}");
    }
}
