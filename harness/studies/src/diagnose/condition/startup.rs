//! The model's start-up transient, and whether a record starts at rest.

use crate::diagnose::evaluate::sampled;
use crate::diagnose::{error, DiagnoseError, FADE_SAMPLES};
use harness_master::RunResult;

/// The start-up window: how long after the start the model's own transient
/// stays above the noise. The run `a` is the drive as recorded, `b` the same
/// drive faded in over `ramp`; after the ramp their difference is the
/// model's free decay. Returns (skip, converged).
pub(super) fn startup(
    a: &RunResult,
    b: &RunResult,
    channels: &[String],
    from: f64,
    times: &[f64],
    sigma: &[f64],
    ramp: f64,
) -> Result<(f64, bool), DiagnoseError> {
    // Over the lead-in too (from the model's start, at the record's interval).
    let dt = cx_dt(times);
    let lead = ((times[0] - from) / dt).round().max(0.0) as usize;
    let mut grid: Vec<f64> = (0..lead).map(|k| from + k as f64 * dt).collect();
    grid.extend_from_slice(times);
    let sa = sampled(a, channels, &grid, None)?;
    let sb = sampled(b, channels, &grid, None)?;
    let t0 = grid[0];
    let span = times[times.len() - 1] - times[0];
    let mut last = t0 + ramp;
    for c in 0..channels.len() {
        // The fade is a small kick; the real start-up transient starts at
        // about the size of the motion itself. Scaled so: the time the kick
        // takes to fall by the factor spread / tolerance.
        let tol = (0.5 * sigma[c]).max(1e-3 * error::spread(&sa[c]));
        // A difference that settles to a constant (an absolute velocity
        // integrated from a different start) is an offset, which the layer
        // takes: the transient is the difference from its settled value.
        let d: Vec<f64> = sa[c].iter().zip(&sb[c]).map(|(a, b)| a - b).collect();
        let mut tail: Vec<f64> = d[d.len() / 2..].to_vec();
        tail.sort_by(|a, b| a.total_cmp(b));
        let settled = tail[tail.len() / 2];
        let peak = d.iter().map(|x| (x - settled).abs()).fold(0.0, f64::max);
        let threshold = peak * tol / error::spread(&sa[c]).max(1e-300);
        for (k, t) in grid.iter().enumerate() {
            if *t > t0 + ramp && (d[k] - settled).abs() > threshold {
                last = last.max(*t);
            }
        }
    }
    // Skipped from the record's first sample (without a lead-in, from the
    // end of the fade).
    let skip = (last - times[0].max(t0 + ramp)).max(0.0);
    let cap = 0.5 * span;
    Ok((skip.min(cap), skip < cap && last < times[0] + span - 0.1 * span))
}

/// Over its first `n` samples `y` moves by no more than its noise (a range
/// of 6 noise deviations `sigma`) and `allowance` times its spread over the
/// record.
pub(super) fn still(y: &[f64], sigma: f64, n: usize, allowance: f64) -> bool {
    let head = &y[..n.min(y.len())];
    let (lo, hi) = head.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(*x), hi.max(*x)));
    hi - lo <= 6.0 * sigma + allowance * error::spread(y)
}

/// A record that starts at rest, as the model does. Every measured channel
/// is still over the first [`FADE_SAMPLES`] samples (within its noise and a
/// fifth of its spread: a channel that answers the drive at once, an
/// acceleration, moves a little from the first sample), and then either
/// stays still over `long_head` samples (an eighth of the dominant period,
/// where a steady motion sweeps at least 0.29 of its amplitude, from a peak,
/// more than a fifth of its spread, 0.14 of it; on a finely sampled record
/// five samples of a steady motion look still), or the drive itself is
/// still over the first samples (`drives_still`: within its noise and a
/// twentieth of its spread; the motion that follows is then the drive's
/// onset, as on a speed bump that starts at t = 0, not a motion under way,
/// where a sine drive moves by up to 0.18 of its spread in five samples even
/// at 250 samples per period).
pub(super) fn starts_at_rest(meas: &[Vec<f64>], sigma: &[f64], long_head: usize, drives_still: bool) -> bool {
    let short = meas.iter().zip(sigma).all(|(m, s)| still(m, *s, FADE_SAMPLES, 0.2));
    let long = meas.iter().zip(sigma).all(|(m, s)| still(m, *s, long_head, 0.2));
    short && (long || drives_still)
}

/// The mean sampling interval of a window.
pub(in crate::diagnose) fn cx_dt(t: &[f64]) -> f64 {
    (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64
}
