//! Conditioning a record before anything is fitted: its timestamps (jitter
//! from printed digits), the replayed drive (band-limited, offsets of rates
//! and accelerations removed) and the start-up ramp used to find how long
//! the model's own transient lasts. docs/measured_data.md gives the reasons.

use serde::Serialize;
use std::f64::consts::PI;

/// Timestamps as read, and what was done about their jitter.
#[derive(Debug, Clone, Serialize)]
pub struct Timestamps {
    /// The sampling interval (median of the differences) [s].
    pub dt: f64,
    pub sample_rate: f64,
    /// Largest |t_k - (t_0 + k dt)| over the record, in sampling intervals.
    pub jitter: f64,
    /// True when the times were replaced by the uniform grid t_0 + k dt.
    pub regularized: bool,
    pub note: String,
}

/// Jitter below this (in intervals) is left alone: it is the float printing.
const JITTER_IGNORED: f64 = 1e-6;
/// Jitter up to this (in intervals) is rounding of printed times: the times
/// are put back on the uniform grid. Above it the record is taken as
/// genuinely non-uniform and kept as it is.
const JITTER_ROUNDING: f64 = 0.5;

/// Detects timestamp jitter and, where it is rounding (a uniform grid
/// printed to few digits), puts the times back on the grid (least-squares
/// line through k -> t_k).
pub fn timestamps(times: &[f64]) -> (Vec<f64>, Timestamps) {
    let n = times.len();
    let mut d: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    d.sort_by(|a, b| a.total_cmp(b));
    let median = d[d.len() / 2];
    // Least squares t_k = a + b k.
    let km = (n - 1) as f64 / 2.0;
    let tm = times.iter().sum::<f64>() / n as f64;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (k, t) in times.iter().enumerate() {
        sxy += (k as f64 - km) * (t - tm);
        sxx += (k as f64 - km) * (k as f64 - km);
    }
    let b = sxy / sxx;
    let a = tm - b * km;
    let jitter = times.iter().enumerate().map(|(k, t)| (t - (a + b * k as f64)).abs()).fold(0.0, f64::max) / b;
    let grid: Vec<f64> = (0..n).map(|k| a + b * k as f64).collect();
    let (out, regularized, note) = if jitter <= JITTER_IGNORED {
        (times.to_vec(), false, "uniform".to_string())
    } else if jitter <= JITTER_ROUNDING {
        (grid, true, format!("times jitter by up to {:.3} of the interval (rounded printing): replaced by the uniform grid {a:.9} + k * {b:.9e} s", jitter))
    } else {
        (times.to_vec(), false, format!("times are not uniform (up to {jitter:.2} intervals off the best grid): kept as read, the replay resamples them linearly"))
    };
    let dt = if regularized { b } else { median };
    (out, Timestamps { dt, sample_rate: 1.0 / dt, jitter, regularized, note })
}

/// The most samples per record interval on the replay's grid.
pub const MAX_UPSAMPLING: usize = 16;

/// Samples per record interval on the replay's grid: enough for two per
/// communication step `step` of the scenario (a record sampled finer than
/// the steps is not refined), at most [`MAX_UPSAMPLING`].
pub fn upsampling(dt: f64, step: f64) -> usize {
    ((2.0 * dt / step).ceil() as usize).clamp(1, MAX_UPSAMPLING)
}
/// The most a scenario's communication step is divided for the replay.
pub const MAX_STEP_DIVISION: usize = 8;

/// The share of a sine's amplitude at frequency `f` that a unit loses when
/// its input is interpolated linearly between communication points `h`
/// apart (as the master gives the slope to the next point): the linear
/// interpolant of samples of a sine carries its frequency at sinc^2(pi f h)
/// of the amplitude, 1 - (pi f h)^2 / 3 for small steps.
pub fn interpolation_loss(f: f64, h: f64) -> f64 {
    let x = PI * f * h;
    let sinc = if x.abs() < 1e-8 { 1.0 } else { x.sin() / x };
    1.0 - sinc * sinc
}

/// The communication step for the replay: the scenario's `step` divided by
/// the least n (at most [`MAX_STEP_DIVISION`]) for which the input
/// interpolation loses at most `budget` of the amplitude at the dominant
/// frequency `f`. Returns (step / n, n).
pub fn replay_step(step: f64, f: f64, budget: f64) -> (f64, usize) {
    let n = (1..=MAX_STEP_DIVISION)
        .find(|n| interpolation_loss(f, step / *n as f64) <= budget)
        .unwrap_or(MAX_STEP_DIVISION);
    (step / n as f64, n)
}

/// Half-width of the interpolation kernel, in record intervals.
const LANCZOS_A: usize = 16;

fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-12 {
        1.0
    } else {
        (PI * x).sin() / (PI * x)
    }
}

/// Band-limited interpolation of uniform samples `y` (interval `dt`, from
/// `t0`) onto a grid `factor` times finer: a Lanczos-windowed sinc of
/// half-width [`LANCZOS_A`] intervals (near the ends the kernel is
/// renormalised over the samples there are). Samples are kept exactly.
pub fn band_limited(t0: f64, dt: f64, y: &[f64], factor: usize) -> (Vec<f64>, Vec<f64>) {
    let n = y.len();
    let m = (n - 1) * factor + 1;
    let a = LANCZOS_A as f64;
    let mut ts = Vec::with_capacity(m);
    let mut ys = Vec::with_capacity(m);
    for j in 0..m {
        let x = j as f64 / factor as f64;
        ts.push(t0 + x * dt);
        if j % factor == 0 {
            ys.push(y[j / factor]);
            continue;
        }
        let k0 = (x.floor() as isize - LANCZOS_A as isize + 1).max(0) as usize;
        let k1 = ((x.floor() as usize) + LANCZOS_A).min(n - 1);
        let (mut s, mut w) = (0.0, 0.0);
        for (k, yk) in y.iter().enumerate().take(k1 + 1).skip(k0) {
            let u = x - k as f64;
            let wk = sinc(u) * sinc(u / a);
            s += wk * yk;
            w += wk;
        }
        ys.push(if w.abs() > 1e-12 { s / w } else { 0.0 });
    }
    (ts, ys)
}

/// Cubic resampling (`error::sample`) onto the uniform grid `times[0] + k dt`.
pub fn uniform(times: &[f64], y: &[f64], dt: f64) -> Vec<f64> {
    let n = ((times[times.len() - 1] - times[0]) / dt).round() as usize + 1;
    let grid: Vec<f64> = (0..n).map(|k| times[0] + dt * k as f64).collect();
    crate::diagnose::error::sample(times, y, &grid)
}

/// The drive replayed: the displacement the source's table takes. A column
/// of order 0 (the signal itself) is the table as recorded (the source's
/// spline interpolates it); one of order 1 (its rate) or 2 (its
/// acceleration) is interpolated band-limited onto a grid `upsampling`
/// times finer and integrated there (a rate by the trapezoidal rule, an
/// acceleration into the displacement whose spline gives it back at the
/// knots: [`spline_displacement`]). A bounded motion has no
/// trend in its displacement, but a record that starts in motion has an
/// unknown initial position and velocity, and a sensor may add an offset:
/// integrated `order` times, these are a polynomial of degree `order` in
/// time, so for a record in motion the least-squares polynomial of that
/// degree is removed from the displacement, once. (Removing a line after
/// each of two integrations is not the same: the slope fitted to a
/// velocity over a fractional number of periods integrates to a parabola
/// that stays, 0.2 of the amplitude at 9 Hz over ten seconds.) A record that
/// starts at rest is integrated from rest at its first sample.
pub struct Drive {
    pub rows: Vec<(f64, f64)>,
    /// The offset removed from the column (order 1 or 2), in its unit.
    pub offset_removed: Option<f64>,
    pub upsampling: usize,
}

/// Removes from `y` (on the grid `t`) its least-squares polynomial of
/// degree `degree` (at most 2); returns the coefficient of `t^degree`.
fn remove_polynomial(t: &[f64], y: &mut [f64], degree: usize) -> f64 {
    assert!(degree <= 2, "a polynomial of degree {degree}");
    let n = t.len() as f64;
    let tm = t.iter().sum::<f64>() / n;
    let half = t.iter().map(|t| (t - tm).abs()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let u: Vec<f64> = t.iter().map(|t| (t - tm) / half).collect();
    // In the scaled time u, so that the normal equations stay well conditioned.
    let mut c = least_squares(y, degree + 1, |k, row| {
        for (i, r) in row.iter_mut().enumerate() {
            *r = u[k].powi(i as i32);
        }
    });
    c.resize(3, 0.0);
    for (uk, yk) in u.iter().zip(y.iter_mut()) {
        *yk -= c[0] + c[1] * uk + c[2] * uk * uk;
    }
    c[degree] / half.powi(degree as i32)
}

/// The least-squares coefficients of `m` basis functions fitted to `y`:
/// `basis(k, row)` fills row with their values at sample k. The normal
/// equations are solved by nalgebra's SVD, so a function that vanishes on
/// the samples gets 0 instead of a division by zero.
fn least_squares(y: &[f64], m: usize, mut basis: impl FnMut(usize, &mut [f64])) -> Vec<f64> {
    let mut ata = nalgebra::DMatrix::<f64>::zeros(m, m);
    let mut atb = nalgebra::DVector::<f64>::zeros(m);
    let mut row = vec![0.0; m];
    for (k, yk) in y.iter().enumerate() {
        basis(k, &mut row);
        let r = nalgebra::DVector::from_column_slice(&row);
        ata.ger(1.0, &r, &r, 1.0);
        atb.axpy(*yk, &r, 1.0);
    }
    let eps = 1e-14 * ata.amax();
    match ata.svd(true, true).solve(&atb, eps) {
        Ok(c) => c.iter().copied().collect(),
        Err(_) => vec![0.0; m],
    }
}

/// The displacement whose cubic spline (the source's table: clamped to zero
/// slope at the start) has the acceleration `a` as its second derivative at
/// every knot (interval `h`), from rest at the first knot. The spline's
/// knot equations, h^2 (m[k-1] + 4 m[k] + m[k+1]) / 6 = y[k+1] - 2 y[k] +
/// y[k-1] and, at a clamped start, y[1] - y[0] = h^2 (2 m[0] + m[1]) / 6,
/// are solved for y with m = a. Integrating twice by the trapezoidal rule
/// and letting the spline differentiate the result twice instead returns
/// the acceleration (omega h)^2 / 12 weak at the knots (0.3 % at 10 Hz on a
/// 512 Hz grid), an error the calibration would take into the parameters.
fn spline_displacement(h: f64, a: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; a.len()];
    if a.len() > 1 {
        y[1] = h * h * (2.0 * a[0] + a[1]) / 6.0;
    }
    for k in 1..a.len().saturating_sub(1) {
        y[k + 1] = 2.0 * y[k] - y[k - 1] + h * h * (a[k - 1] + 4.0 * a[k] + a[k + 1]) / 6.0;
    }
    y
}

/// `in_motion`: false for a record that starts at rest, whose rate and
/// acceleration are integrated from rest at the first sample (nothing removed).
pub fn drive(
    t0: f64,
    dt: f64,
    column: &[f64],
    order: usize,
    upsampling: usize,
    fade: Option<usize>,
    in_motion: bool,
) -> Drive {
    let integrate = |h: f64, f: &[f64]| -> Vec<f64> {
        let mut out = vec![0.0; f.len()];
        for k in 1..f.len() {
            out[k] = out[k - 1] + 0.5 * h * (f[k] + f[k - 1]);
        }
        out
    };
    let mut column = column.to_vec();
    if let Some(n) = fade {
        column = faded_in(&column, n);
    }
    if order == 0 {
        // The signal itself: the source's table interpolates it (a
        // displacement carries trends a sinc would ring on).
        let ts: Vec<f64> = (0..column.len()).map(|k| t0 + dt * k as f64).collect();
        return Drive { rows: ts.into_iter().zip(column).collect(), offset_removed: None, upsampling: 1 };
    }
    let (ts, mut ys) = band_limited(t0, dt, &column, upsampling);
    let h = dt / upsampling as f64;
    let mut offset_removed = None;
    ys = if order == 2 { spline_displacement(h, &ys) } else { integrate(h, &ys) };
    if in_motion {
        // The column's offset c integrates to c t^order / order!.
        let factorial = if order == 2 { 2.0 } else { 1.0 };
        offset_removed = Some(factorial * remove_polynomial(&ts, &mut ys, order));
    }
    Drive { rows: ts.into_iter().zip(ys).collect(), offset_removed, upsampling }
}

/// The driving column faded in: multiplied by a raised-cosine ramp from 0
/// at its first sample to 1 at its `n`-th (unchanged after). Replayed beside
/// the column as recorded, the two runs differ only by the response to the
/// first `n` samples, which is the model's free decay from then on: small
/// when the record starts at rest as the model does, the start-up transient
/// when it starts in motion.
pub fn faded_in(column: &[f64], n: usize) -> Vec<f64> {
    column
        .iter()
        .enumerate()
        .map(|(k, y)| {
            let u = (k as f64 / n as f64).min(1.0);
            y * 0.5 * (1.0 - (PI * u).cos())
        })
        .collect()
}

/// The most harmonics of a periodic part (the fundamental included), all
/// below 0.45 of the sample rate.
const PERIODIC_HARMONICS: usize = 8;
/// A drive is periodic when its fundamental and harmonics hold at least this
/// share of its variance (a sine dwell with 1 % noise: 0.9999; a band of
/// random motion: well below).
pub const PERIODIC_SHARE: f64 = 0.95;
/// ... over at least this many periods of its fundamental: over a few, a
/// fundamental and 8 harmonics fitted at a free frequency also fit most of a
/// short random record (3 s of 0.5-12.5 Hz road motion held 95 %).
pub const PERIODIC_MIN_PERIODS: f64 = 10.0;

/// The share of a drive's variance above its noise that its periodic part
/// holds: `share` (of the whole variance) over 1 - sigma^2 / variance, for
/// a drive that is mostly signal (noise under half its variance; a noise
/// estimate larger than that is taken as an overstatement, as 4th
/// differences give on a band sampled near Nyquist, and the share is kept
/// as it is). A sine dwell read by an accelerometer whose noise is 40 % of
/// its deviation holds 86 % of its variance in its periodic part, and all
/// of what is not noise.
pub fn share_above_noise(share: f64, y: &[f64], sigma: f64) -> f64 {
    let n = y.len().max(1) as f64;
    let m = y.iter().sum::<f64>() / n;
    let var = y.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n;
    let ratio = if var > 0.0 { sigma * sigma / var } else { 1.0 };
    if ratio < 0.5 {
        (share / (1.0 - ratio)).min(1.0)
    } else {
        share
    }
}

/// The periodic part of a uniform record: mean + sum over k of a_k cos(2 pi
/// k f (t - t0)) + b_k sin(...), by least squares.
#[derive(Debug, Clone)]
pub struct Periodic {
    pub frequency: f64,
    /// The share of the variance it holds.
    pub share: f64,
    t0: f64,
    mean: f64,
    terms: Vec<(f64, f64)>,
}

impl Periodic {
    /// The least-squares fit at the frequency `f` of samples `y` at `t0 + k dt`.
    pub fn fit(t0: f64, dt: f64, y: &[f64], f: f64) -> Periodic {
        let harmonics = ((0.45 / (f * dt)).floor() as usize).clamp(1, PERIODIC_HARMONICS);
        let c = least_squares(y, 1 + 2 * harmonics, |k, row| {
            row[0] = 1.0;
            for h in 1..=harmonics {
                let (s, c) = (2.0 * PI * h as f64 * f * k as f64 * dt).sin_cos();
                row[2 * h - 1] = c;
                row[2 * h] = s;
            }
        });
        let mut p = Periodic {
            frequency: f,
            share: 0.0,
            t0,
            mean: c[0],
            terms: (1..=harmonics).map(|k| (c[2 * k - 1], c[2 * k])).collect(),
        };
        let my = y.iter().sum::<f64>() / y.len() as f64;
        let var: f64 = y.iter().map(|v| (v - my) * (v - my)).sum();
        let res: f64 = y.iter().enumerate().map(|(k, v)| (v - p.at(t0 + k as f64 * dt)).powi(2)).sum();
        p.share = if var > 0.0 { 1.0 - res / var } else { 0.0 };
        p
    }

    /// The fit at the frequency within one spectral bin (1 / span) of
    /// `f_guess` that holds the most variance: the spectrum's peak is
    /// interpolated to a fraction of a bin, and a phase that drifts over the
    /// record would leave the periodic part wrong at both ends.
    pub fn of(t0: f64, dt: f64, y: &[f64], f_guess: f64) -> Periodic {
        let bin = 1.0 / (dt * (y.len() - 1) as f64);
        let dim = crate::diagnose::fit::Dim::linear((f_guess - bin).max(0.5 * f_guess), f_guess + bin);
        let m = crate::diagnose::fit::minimize(&[dim], Some(&[f_guess]), 40, |f| -Periodic::fit(t0, dt, y, f[0]).share);
        Periodic::fit(t0, dt, y, m.x[0])
    }

    pub fn at(&self, t: f64) -> f64 {
        let w = 2.0 * PI * self.frequency * (t - self.t0);
        self.mean
            + self
                .terms
                .iter()
                .enumerate()
                .map(|(k, (a, b))| {
                    let (s, c) = ((k + 1) as f64 * w).sin_cos();
                    a * c + b * s
                })
                .sum::<f64>()
    }
}

/// A record that starts in motion under a periodic drive: the model is
/// started `n` samples early, on the drive's periodic part (which joins the
/// record's first sample within its noise), so that a slow or chaotic
/// start-up (a double well) is over before the first sample compared.
/// Returns the column with the lead-in before it, and its first time.
pub fn with_lead_in(t0: f64, dt: f64, y: &[f64], p: &Periodic, n: usize) -> (f64, Vec<f64>) {
    let start = t0 - n as f64 * dt;
    let mut out: Vec<f64> = (0..n).map(|k| p.at(start + k as f64 * dt)).collect();
    out.extend_from_slice(y);
    (start, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_periodic_drive_is_found_and_continued_before_its_first_sample() {
        // 9.13 Hz (between spectral bins) and its 2nd harmonic at 64 Hz, 10 s,
        // with a little deterministic "noise"; the guess a third of a bin off.
        let (dt, f) = (1.0 / 64.0, 9.13);
        let sig = |t: f64| 0.3 + (2.0 * PI * f * t + 0.4).sin() + 0.1 * (4.0 * PI * f * t).cos();
        let t0 = 2.5;
        let y: Vec<f64> = (0..640).map(|k| sig(t0 + k as f64 * dt) + 0.01 * ((k * 7919) % 13) as f64 / 13.0).collect();
        let p = Periodic::of(t0, dt, &y, f + 0.033);
        assert!((p.frequency / f - 1.0).abs() < 2e-4, "{}", p.frequency);
        assert!(p.share > 0.999, "{}", p.share);
        let (start, ext) = with_lead_in(t0, dt, &y, &p, 128);
        assert!((start - (t0 - 2.0)).abs() < 1e-12 && ext.len() == 768);
        // The lead-in is the signal before the record, continued to its first sample.
        for (k, e) in ext.iter().take(128).enumerate() {
            let t = start + k as f64 * dt;
            assert!((e - sig(t) - 0.005).abs() < 0.01, "t {t}: {e} against {}", sig(t));
        }
        // Two incommensurate tones are not periodic.
        let z: Vec<f64> = (0..640)
            .map(|k| (2.0 * PI * 9.13 * k as f64 * dt).sin() + (2.0 * PI * 5.71 * k as f64 * dt).sin())
            .collect();
        assert!(Periodic::of(0.0, dt, &z, 9.13).share < PERIODIC_SHARE);
    }

    #[test]
    fn a_sine_read_through_a_noisy_accelerometer_is_periodic_above_its_noise() {
        // 4 Hz at 50 Hz over 29 s, white noise of 40 % of the sine's deviation
        // (uniform, of the same variance).
        let dt = 1.0 / 50.0;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut noise = || ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 12f64.sqrt();
        let y: Vec<f64> = (0..1450)
            .map(|k| (2.0 * PI * 4.0 * k as f64 * dt).sin() + 0.4 * std::f64::consts::FRAC_1_SQRT_2 * noise())
            .collect();
        let p = Periodic::of(0.0, dt, &y, 4.0);
        // Of the whole variance, 1 / 1.16 is periodic: below the 95 % a lead-in needs.
        assert!((p.share - 1.0 / 1.16).abs() < 0.02 && p.share < PERIODIC_SHARE, "{}", p.share);
        let sigma = crate::diagnose::error::noise_sigma(&y);
        let above = share_above_noise(p.share, &y, sigma);
        assert!(above >= PERIODIC_SHARE, "{above} (noise {sigma})");
        // Two incommensurate tones stay below it whatever the noise estimate.
        let z: Vec<f64> = (0..1450)
            .map(|k| (2.0 * PI * 4.0 * k as f64 * dt).sin() + 0.5 * (2.0 * PI * 2.71 * k as f64 * dt).sin())
            .collect();
        let pz = Periodic::of(0.0, dt, &z, 4.0);
        assert!(share_above_noise(pz.share, &z, crate::diagnose::error::noise_sigma(&z)) < PERIODIC_SHARE);
    }

    #[test]
    fn the_replay_step_keeps_the_input_interpolation_within_its_budget() {
        // The linear interpolant of samples of a sine, h apart, integrated
        // against the sine over whole periods: its share of the amplitude.
        let (f, h) = (10.7, 4e-3);
        let w = 2.0 * PI * f;
        let n = 200_000;
        let span = 50.0 / f;
        let (mut s, mut e) = (0.0, 0.0);
        for k in 0..n {
            let t = (k as f64 + 0.5) * span / n as f64;
            let (i, r) = ((t / h).floor(), (t / h).fract());
            let lin = (1.0 - r) * (w * i * h + 0.3).sin() + r * (w * (i + 1.0) * h + 0.3).sin();
            s += lin * (w * t + 0.3).sin();
            e += (w * t + 0.3).sin().powi(2);
        }
        let share = s / e;
        assert!(
            (1.0 - share - interpolation_loss(f, h)).abs() < 2e-5,
            "{} against {}",
            1.0 - share,
            interpolation_loss(f, h)
        );
        // 0.6 % lost at 4 ms; a budget of 0.17 % asks for half the step.
        assert!((interpolation_loss(f, h) - 0.0060).abs() < 1e-4);
        assert_eq!(replay_step(h, f, 0.0017), (2e-3, 2));
        assert_eq!(replay_step(h, 1.0, 0.0017), (h, 1));
        assert_eq!(replay_step(h, f, 0.0).1, MAX_STEP_DIVISION);
    }

    #[test]
    fn rounded_times_are_put_back_on_the_grid() {
        let dt = 1.0 / 64.0;
        let printed: Vec<f64> = (0..640).map(|k| format!("{:.5}", 3.0 + k as f64 * dt).parse().unwrap()).collect();
        let (t, ts) = timestamps(&printed);
        assert!(ts.regularized && ts.jitter > 1e-4 && ts.jitter < 0.5, "{ts:?}");
        assert!((ts.dt - dt).abs() < 1e-9, "{}", ts.dt);
        assert!(t.iter().enumerate().all(|(k, t)| (t - (3.0 + k as f64 * dt)).abs() < 1e-7));
    }

    #[test]
    fn a_sine_at_seven_samples_a_period_keeps_its_amplitude() {
        // 9 Hz at 64 Hz: the linear interpolation of the samples loses
        // amplitude between them; the band-limited one does not.
        let (f, dt) = (9.0, 1.0 / 64.0);
        let y: Vec<f64> = (0..640).map(|k| (2.0 * PI * f * k as f64 * dt).sin()).collect();
        let (ts, ys) = band_limited(0.0, dt, &y, 16);
        let mid = ts.len() / 4..3 * ts.len() / 4;
        let err = mid.clone().map(|j| (ys[j] - (2.0 * PI * f * ts[j]).sin()).abs()).fold(0.0, f64::max);
        assert!(err < 2e-3, "max error {err}");
        // Twice integrated from an acceleration: the displacement's amplitude 1/w^2.
        let a: Vec<f64> = (0..640).map(|k| -(2.0 * PI * f * k as f64 * dt).sin() * (2.0 * PI * f).powi(2)).collect();
        let d = drive(0.0, dt, &a, 2, 16, None, true);
        let amp = d.rows[mid.clone()].iter().map(|r| r.1.abs()).fold(0.0, f64::max);
        assert!((amp - 1.0).abs() < 5e-3, "displacement amplitude {amp}");
        // A sensor offset on the acceleration is what is removed, and the
        // displacement is the same.
        let shifted: Vec<f64> = a.iter().map(|a| a + 0.7).collect();
        let e = drive(0.0, dt, &shifted, 2, 16, None, true);
        let offset = e.offset_removed.expect("in motion");
        assert!((offset - 0.7).abs() < 0.05, "offset removed {offset}");
        let diff = d.rows.iter().zip(&e.rows).map(|(p, q)| (p.1 - q.1).abs()).fold(0.0, f64::max);
        // (The offset's parabola reaches 35 m here; what is left of it after
        // the removal is its rounding, a few 1e-11 of it.)
        assert!(diff < 1e-8, "displacements differ by {diff}");
    }
}
