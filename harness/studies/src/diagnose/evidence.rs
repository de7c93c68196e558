//! The model class read from the record before any fit (stage 2 of the
//! loop): lines in a response that its drive does not hold (sub-harmonics,
//! harmonics, combination tones), the coherence between drive and response,
//! and, after the calibration, a response level the declared box cannot
//! reach. Each finding names a signature kind; the effects whose units
//! declare that kind are fitted jointly with the uncertain parameters from
//! global starts (and, having the most dimensions, are started first).

use super::effects::spectrum;
use model_description::Signature;
use serde::Serialize;

/// A response line must stand this many times above the median of its
/// channel's spectrum (for noise, Rayleigh-distributed bins, the chance
/// that one bin passes 8 medians is about 1e-19).
pub const LINE_SNR: f64 = 8.0;
/// A drive bin is empty when it is within this many times the median of
/// the drive's spectrum (its noise), over the bins a Hann window smears a
/// line into.
pub const DRIVE_EMPTY: f64 = 3.0;
/// The most lines reported per channel (the strongest).
pub const MAX_LINES: usize = 10;
/// Coherence below this where the drive has power, with the response well
/// above its noise, says the response is not a linear function of the drive.
pub const LOW_COHERENCE: f64 = 0.8;

/// One piece of evidence: the kind, where it was seen, how strong (the
/// line's amplitude relative to the channel's largest line, or 1 -
/// coherence), and what was seen.
#[derive(Debug, Clone, Serialize)]
pub struct Finding {
    pub signature: Signature,
    pub channel: String,
    pub strength: f64,
    pub text: String,
}

/// A line of a response at a frequency where the drive holds nothing.
#[derive(Debug, Clone, Serialize)]
pub struct Line {
    pub channel: String,
    /// [Hz]
    pub frequency: f64,
    /// Relative to the channel's largest line.
    pub relative: f64,
    /// The line's relation to the drive's dominant frequency f0: `f0/2`,
    /// `3 f0`, or `other`.
    pub relation: String,
}

/// What the record says about the model class (report.json `evidence`).
#[derive(Debug, Clone, Serialize, Default)]
pub struct RecordEvidence {
    /// The drive's dominant frequency [Hz] (of the first measured channel
    /// without a drive).
    pub drive_frequency: f64,
    /// Lines in a response that the drive does not hold.
    pub lines: Vec<Line>,
    /// Per channel, the mean magnitude-squared coherence with the drive
    /// over the bins where the drive has power.
    pub coherence: Vec<(String, f64)>,
    pub findings: Vec<Finding>,
}

impl RecordEvidence {
    /// The signature kinds found, strongest first.
    /// The largest q of a line at f0/q in any response (None: no sub-harmonic).
    pub fn subharmonic_order(&self) -> Option<usize> {
        self.lines.iter().filter_map(|l| l.relation.strip_prefix("f0/")?.parse::<usize>().ok()).max()
    }

    pub fn kinds(&self) -> Vec<Signature> {
        let mut f = self.findings.clone();
        f.sort_by(|a, b| b.strength.total_cmp(&a.strength));
        let mut out: Vec<Signature> = Vec::new();
        for x in f {
            if !out.contains(&x.signature) {
                out.push(x.signature);
            }
        }
        out
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return 0.0;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    s[s.len() / 2]
}

/// How a frequency relates to the drive's f0 (within a bin `df`): a
/// sub-harmonic f0/n (n = 2, 3), a harmonic n f0 (n = 2..10), else other.
fn relation(f: f64, f0: f64, df: f64) -> (String, Option<Signature>) {
    for n in [2.0, 3.0] {
        if (f - f0 / n).abs() <= 1.5 * df {
            return (format!("f0/{n}"), Some(Signature::SubHarmonic));
        }
    }
    for n in 2..=10 {
        if (f - n as f64 * f0).abs() <= 1.5 * df * n as f64 {
            let kind = if n % 2 == 1 { Signature::OddHarmonics } else { Signature::EvenHarmonics };
            return (format!("{n} f0"), Some(kind));
        }
    }
    (String::from("other"), None)
}

/// The lines of `response` where `drive` holds nothing (both sampled at
/// `at`): local maxima of the response's amplitude spectrum above
/// [`LINE_SNR`] medians whose drive bins, two either side, are within
/// [`DRIVE_EMPTY`] medians of the drive's spectrum.
pub fn lines_not_in_drive(at: &[f64], drive: &[f64], response: &[f64], f0: f64, channel: &str) -> Vec<Line> {
    let sx = spectrum(at, drive);
    let sy = spectrum(at, response);
    if sx.len() < 16 || sx.len() != sy.len() {
        return vec![];
    }
    let df = sx[1].0 - sx[0].0;
    let mx = median(&sx.iter().map(|p| p.1).collect::<Vec<_>>());
    let my = median(&sy.iter().map(|p| p.1).collect::<Vec<_>>());
    let top = sy.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-300);
    let mut out = Vec::new();
    for k in 2..sy.len() - 2 {
        let a = sy[k].1;
        if !(a > LINE_SNR * my && a >= sy[k - 1].1 && a >= sy[k + 1].1 && a > 1e-3 * top) {
            continue;
        }
        let drive_near = (k - 2..=k + 2).map(|j| sx[j].1).fold(0.0, f64::max);
        if drive_near > DRIVE_EMPTY * mx {
            continue;
        }
        let (rel, _) = relation(sy[k].0, f0, df);
        out.push(Line { channel: channel.to_string(), frequency: sy[k].0, relative: a / top, relation: rel });
    }
    out
}

/// Magnitude-squared coherence of `y` with `x` (Welch: Hann segments of a
/// quarter of the record, half overlapping), averaged over the bins where
/// both powers are above a hundredth of their largest;
/// None for a record too short to split.
pub fn coherence(x: &[f64], y: &[f64]) -> Option<f64> {
    use rustfft::num_complex::Complex;
    let n = x.len().min(y.len());
    let len = n / 4;
    if len < 32 {
        return None;
    }
    let w: Vec<f64> =
        (0..len).map(|k| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / len as f64).cos()).collect();
    let fft = rustfft::FftPlanner::new().plan_fft_forward(len);
    let bins = len / 2;
    let (mut pxx, mut pyy) = (vec![0.0; bins], vec![0.0; bins]);
    let mut pxy = vec![Complex::new(0.0, 0.0); bins];
    let mut start = 0;
    while start + len <= n {
        let seg = |v: &[f64]| {
            let m = v[start..start + len].iter().sum::<f64>() / len as f64;
            let mut b: Vec<Complex<f64>> =
                v[start..start + len].iter().zip(&w).map(|(a, w)| Complex::new((a - m) * w, 0.0)).collect();
            fft.process(&mut b);
            b
        };
        let (fx, fy) = (seg(x), seg(y));
        for k in 1..bins {
            pxx[k] += fx[k].norm_sqr();
            pyy[k] += fy[k].norm_sqr();
            pxy[k] += fx[k].conj() * fy[k];
        }
        start += len / 2;
    }
    let top = pxx.iter().copied().fold(0.0, f64::max);
    let top_y = pyy.iter().copied().fold(0.0, f64::max);
    let (mut sum, mut count) = (0.0, 0usize);
    for k in 1..bins {
        // Where both have power: a displacement drive's power lies low, an
        // acceleration's high, and a bin where either is at its noise says
        // nothing about linearity.
        if pxx[k] > 1e-2 * top && pyy[k] > 1e-2 * top_y {
            sum += pxy[k].norm_sqr() / (pxx[k] * pyy[k]);
            count += 1;
        }
    }
    (count > 0).then(|| sum / count as f64)
}

/// The record's evidence: per measured channel, the lines its drive does
/// not hold and its coherence with the drive (with no driving column, the
/// first measured channel stands in for the drive and only its harmonics
/// relations are read). `floor` is each channel's noise over its spread:
/// a low coherence counts only for a channel well above its noise.
pub fn read(
    at: &[f64],
    drive: Option<&[f64]>,
    f0: f64,
    channels: &[String],
    meas: &[Vec<f64>],
    floor: &[f64],
) -> RecordEvidence {
    let mut ev = RecordEvidence { drive_frequency: f0, ..RecordEvidence::default() };
    let Some(x) = drive else { return ev };
    let df = 1.0 / (at[at.len() - 1] - at[0]).max(1e-300);
    for (c, name) in channels.iter().enumerate() {
        let mut lines = lines_not_in_drive(at, x, &meas[c], f0, name);
        // One finding per kind and channel, from its strongest line.
        let mut by_kind: Vec<(Signature, usize, Line)> = Vec::new();
        for l in &lines {
            let kind = relation(l.frequency, f0, df).1;
            let kinds: &[Signature] = match kind {
                Some(Signature::SubHarmonic) => &[Signature::SubHarmonic],
                Some(Signature::OddHarmonics) => &[Signature::OddHarmonics],
                Some(Signature::EvenHarmonics) => &[Signature::EvenHarmonics, Signature::Asymmetry],
                _ if l.frequency > 5.0 * f0 => &[Signature::Ripple],
                // A combination tone: any nonlinearity of the stiffness.
                _ => &[Signature::OddHarmonics, Signature::EvenHarmonics],
            };
            for k in kinds {
                match by_kind.iter_mut().find(|(s, _, _)| s == k) {
                    Some((_, n, best)) => {
                        *n += 1;
                        if l.relative > best.relative {
                            *best = l.clone();
                        }
                    }
                    None => by_kind.push((*k, 1, l.clone())),
                }
            }
        }
        for (k, n, l) in by_kind {
            ev.findings.push(Finding {
                signature: k,
                channel: name.clone(),
                strength: l.relative,
                text: format!(
                    "{name} has {n} line{} where the drive holds nothing, the strongest at {:.3} Hz ({}, {:.1} % of its largest): no linear model makes {}",
                    if n == 1 { "" } else { "s" },
                    l.frequency,
                    l.relation,
                    100.0 * l.relative,
                    if n == 1 { "it" } else { "them" }
                ),
            });
        }
        // The strongest few, for the report.
        lines.sort_by(|a, b| b.relative.total_cmp(&a.relative));
        lines.truncate(MAX_LINES);
        ev.lines.extend(lines);
        if let Some(coh) = coherence(x, &meas[c]) {
            ev.coherence.push((name.clone(), coh));
            if coh < LOW_COHERENCE && floor.get(c).is_some_and(|f| *f < 0.1) {
                for k in [Signature::OddHarmonics, Signature::RateSign] {
                    ev.findings.push(Finding {
                        signature: k,
                        channel: name.clone(),
                        strength: 1.0 - coh,
                        text: format!(
                            "{name}: coherence with the drive {coh:.2} where the drive has power, with the noise at {:.1} % of the spread: the response is not a linear function of the drive",
                            100.0 * floor[c]
                        ),
                    });
                }
            }
        }
    }
    ev
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Uniform noise in [-0.5, 0.5), the same for the same k.
    fn noise(k: usize) -> f64 {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(k as u64);
        (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    #[test]
    fn a_period_doubled_response_shows_its_sub_harmonic_and_a_linear_one_none() {
        let fs = 64.0;
        let at: Vec<f64> = (0..4096).map(|k| k as f64 / fs).collect();
        let drive: Vec<f64> =
            at.iter().enumerate().map(|(k, t)| (2.0 * PI * 18.0 * t).sin() + 0.01 * noise(k)).collect();
        let doubled: Vec<f64> = at
            .iter()
            .enumerate()
            .map(|(k, t)| (2.0 * PI * 9.0 * t).sin() + 0.3 * (2.0 * PI * 18.0 * t + 0.4).sin() + 0.01 * noise(k + 7))
            .collect();
        let linear: Vec<f64> =
            at.iter().enumerate().map(|(k, t)| 0.5 * (2.0 * PI * 18.0 * t - 0.7).sin() + 0.01 * noise(k + 7)).collect();
        let ch = vec!["a.v".to_string(), "a.w".to_string()];
        let ev = read(&at, Some(&drive), 18.0, &ch, &[doubled, linear], &[0.01, 0.01]);
        assert_eq!(ev.kinds()[0], Signature::SubHarmonic, "{ev:#?}");
        assert!(ev.lines.iter().all(|l| l.channel == "a.v"), "the linear channel shows no line: {ev:#?}");
        let line = &ev.lines[0];
        assert!((line.frequency - 9.0).abs() < 0.05 && line.relation == "f0/2", "{line:?}");
        // The orbit repeats every two drive periods: four versions to start on.
        assert_eq!(ev.subharmonic_order(), Some(2));
        // Both respond coherently at the drive's line.
        assert!(ev.coherence.iter().all(|(_, c)| *c > 0.9), "{:?}", ev.coherence);
    }

    #[test]
    fn a_cubic_response_shows_its_third_harmonic() {
        let fs = 200.0;
        let at: Vec<f64> = (0..4000).map(|k| k as f64 / fs).collect();
        let drive: Vec<f64> =
            at.iter().enumerate().map(|(k, t)| (2.0 * PI * 5.0 * t).sin() + 0.01 * noise(k)).collect();
        let y: Vec<f64> = drive.iter().map(|x| x + 0.2 * x * x * x).collect();
        let ev = read(&at, Some(&drive), 5.0, &["a.y".to_string()], &[y], &[0.01]);
        assert!(ev.lines.iter().any(|l| l.relation == "3 f0"), "{ev:#?}");
        assert_eq!(ev.kinds()[0], Signature::OddHarmonics);
        assert_eq!(ev.subharmonic_order(), None, "a harmonic is no sub-harmonic");
    }

    #[test]
    fn a_response_to_broadband_noise_through_a_linear_filter_is_coherent() {
        let n = 8192;
        let x: Vec<f64> = (0..n).map(noise).collect();
        let mut y = vec![0.0; n];
        for k in 1..n {
            y[k] = 0.9 * y[k - 1] + 0.1 * x[k];
        }
        let c = coherence(&x, &y).expect("long enough");
        assert!(c > 0.95, "{c}");
        // A response that is the drive's square is not.
        let sq: Vec<f64> = x.iter().map(|v| v * v).collect();
        assert!(coherence(&x, &sq).expect("long enough") < 0.2);
    }
}
