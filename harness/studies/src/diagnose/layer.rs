//! The measurement layer every channel passes: y_meas = sign * y_sim + offset.
//! A record's polarity is a wiring choice and its offset a DAQ's, neither a
//! property of the model: both are found in closed form at every evaluation
//! and carried unchanged to the held-out part. The sign is the one of the two
//! with the smaller sum of squares on the fit part. The offset is the mean
//! residual over the fit part for a record that starts in motion; a record
//! that starts at rest, as the model does, is compared without one (an
//! offset there would absorb an effect that acts from the first sample, a
//! friction that sticks, a diode's deficit). They are reported, never
//! offered as effects.

use super::error::Split;
use serde::Serialize;

/// One channel's layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelLayer {
    /// +1 as recorded, -1 reversed.
    pub sign: f64,
    /// In the channel's unit.
    pub offset: f64,
}

/// The best sign of `sim` against `meas` (the fit part), and the offset that
/// sign gives (none when `with_offset` is false).
pub fn channel(meas: &[f64], sim: &[f64], with_offset: bool) -> ChannelLayer {
    let len = meas.len() as f64;
    let (mm, ms) = (meas.iter().sum::<f64>() / len, sim.iter().sum::<f64>() / len);
    // SSR(s) = sum (m - mm - s (y - ms))^2 = Smm - 2 s Smy + Syy: the sign of Smy wins.
    let smy: f64 = meas.iter().zip(sim).map(|(m, y)| (m - mm) * (y - ms)).sum();
    let sign = if smy < 0.0 { -1.0 } else { 1.0 };
    let offset = if with_offset { mm - sign * ms } else { 0.0 };
    ChannelLayer { sign, offset }
}

/// Applies the layer to every channel: (the simulated channels as the
/// record sees them, the layers).
pub fn fit(
    meas: &[Vec<f64>],
    raw: &[Vec<f64>],
    split: &Split,
    with_offset: bool,
) -> (Vec<Vec<f64>>, Vec<ChannelLayer>) {
    let mut sims = Vec::with_capacity(raw.len());
    let mut layers = Vec::with_capacity(raw.len());
    for (m, y) in meas.iter().zip(raw) {
        let l = channel(&m[split.fit.clone()], &y[split.fit.clone()], with_offset);
        sims.push(y.iter().map(|v| l.sign * v + l.offset).collect());
        layers.push(l);
    }
    (sims, layers)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reversed_offset_channel_is_recovered() {
        let y: Vec<f64> = (0..200).map(|k| (k as f64 * 0.3).sin()).collect();
        let m: Vec<f64> = y.iter().map(|v| -v + 0.7).collect();
        let l = channel(&m, &y, true);
        assert_eq!(l.sign, -1.0);
        assert!((l.offset - 0.7).abs() < 1e-12, "{l:?}");
    }
}
