//! The profile's tests: PSD and variance of iso8608 against ISO 8608, the
//! derivatives against central differences, exact bump, harmonic, chirp and
//! band_random amplitudes, the Fresnel functions against quadrature, the
//! table spline, parameter errors, and the cost of a sample.

use super::chirp::{
    fresnel_aux, fresnel_aux_signed, fresnel_cs_series, fresnel_fg_cf, fresnel_fgh_asymptotic, Z_ASYMPTOTIC, Z_SERIES,
};
use super::*;
use rustfft::{num_complex::Complex, FftPlanner};
use std::f64::consts::{FRAC_1_PI, FRAC_PI_2, PI, TAU};

#[test]
fn a_contact_patch_averages_the_profile_over_its_length() {
    // At 1 m/s the distance is the time. The patch profile against the
    // point profile averaged over [x - L/2, x + L/2] numerically (the
    // trapezoid rule on 4000 intervals), up to the constant that puts
    // each profile at 0 at the start: differences to x0 are compared.
    let point = RoadParams { kind: ProfileKind::Iso8608, speed: 1.0, ..Default::default() };
    let l = 0.2;
    let patch = RoadParams { contact_length: l, ..point.clone() };
    let (a, b) = (Profile::new(&point).unwrap(), Profile::new(&patch).unwrap());
    let average = |x: f64| {
        let n = 4000;
        (0..=n)
            .map(|i| {
                let w = if i == 0 || i == n { 0.5 } else { 1.0 };
                w * a.sample(x - 0.5 * l + l * i as f64 / n as f64).y
            })
            .sum::<f64>()
            / n as f64
    };
    let x0 = 5.0;
    let (a0, b0) = (average(x0), b.sample(x0).y);
    let mut worst: f64 = 0.0;
    let mut rough: f64 = 0.0;
    for k in 1..40 {
        let x = x0 + 0.37 * k as f64;
        worst = worst.max(((b.sample(x).y - b0) - (average(x) - a0)).abs());
        rough = rough.max((a.sample(x).y - a.sample(x0).y - (average(x) - a0)).abs());
    }
    println!("patch 0.2 m: |patch - averaged point| <= {worst:.2e} m; the point profile differs from its average by up to {rough:.2e} m");
    assert!(worst < 1e-7, "{worst}");
    assert!(rough > 100.0 * worst, "the patch must matter on class C at 18 cycle/m: {rough}");
    // A negative length is refused, with its name.
    let e = Profile::new(&RoadParams { contact_length: -0.1, ..point }).unwrap_err().to_string();
    assert!(e.contains("contact_length"), "{e}");
}
fn params(kind: ProfileKind) -> RoadParams {
    RoadParams { kind, ..RoadParams::default() }
}

/// One-sided Welch PSD (Hann, 50 % overlap, segment mean removed); returns
/// (psd, bin width). Units: x² per unit of frequency.
pub(super) fn welch(x: &[f64], fs: f64, nseg: usize) -> (Vec<f64>, f64) {
    let fft = FftPlanner::<f64>::new().plan_fft_forward(nseg);
    let w: Vec<f64> = (0..nseg).map(|i| 0.5 * (1.0 - (TAU * i as f64 / nseg as f64).cos())).collect();
    let u: f64 = w.iter().map(|v| v * v).sum();
    let mut acc = vec![0.0; nseg / 2 + 1];
    let mut count = 0usize;
    let mut start = 0;
    let mut buf = vec![Complex::new(0.0, 0.0); nseg];
    while start + nseg <= x.len() {
        let seg = &x[start..start + nseg];
        let mean = seg.iter().sum::<f64>() / nseg as f64;
        for i in 0..nseg {
            buf[i] = Complex::new((seg[i] - mean) * w[i], 0.0);
        }
        fft.process(&mut buf);
        for (k, a) in acc.iter_mut().enumerate() {
            *a += buf[k].norm_sqr();
        }
        count += 1;
        start += nseg / 2;
    }
    assert!(count >= 2, "record too short for Welch");
    let scale = 1.0 / (fs * u * count as f64);
    let psd =
        acc.iter().enumerate().map(|(k, a)| a * scale * if k == 0 || k == nseg / 2 { 1.0 } else { 2.0 }).collect();
    (psd, fs / nseg as f64)
}

/// Band power of the estimate over bins with centre in [lo, hi), and the range
/// [first bin's lower edge, last bin's upper edge] it covers.
fn band_power(psd: &[f64], df: f64, lo: f64, hi: f64) -> (f64, f64, f64) {
    let k0 = (lo / df).ceil() as usize;
    let k1 = ((hi / df).ceil() as usize).min(psd.len()); // exclusive
    assert!(k1 > k0 + 8, "too few bins in band {lo}..{hi}");
    let p: f64 = psd[k0..k1].iter().sum::<f64>() * df;
    (p, (k0 as f64 - 0.5) * df, (k1 as f64 - 0.5) * df)
}

fn iso_gd_integral(class: i32, a: f64, b: f64) -> f64 {
    iso8608_gd0(class) * ISO_N0 * ISO_N0 * (1.0 / a - 1.0 / b)
}

/// Samples y(x) of `prof` on a uniform spatial grid.
fn spatial_record(prof: &Profile, dx: f64, len: f64) -> Vec<f64> {
    let n = (len / dx) as usize;
    (0..n).map(|i| prof.sample(i as f64 * dx / prof.speed()).y).collect()
}

/// Octave-band errors (estimate/expected − 1) of an ISO realisation, against the
/// PSD of `ref_class`: coarse tier (dx 1/8 m, 32 km) for bands ending at or below
/// 0.5 cycle/m (aliasing from the n⁻² tail above the 4 cycle/m Nyquist frequency
/// is below 0.2 %), fine tier (dx 1/48 m, 1.5 km) above.
fn iso_octave_errors(p: &RoadParams, ref_class: i32) -> Vec<(f64, f64, f64)> {
    let prof = Profile::new(p).unwrap();
    let coarse = spatial_record(&prof, 0.125, 32_000.0);
    let fine = spatial_record(&prof, 1.0 / 48.0, 1_500.0);
    let (pc, dfc) = welch(&coarse, 8.0, 16384);
    let (pf, dff) = welch(&fine, 48.0, 4096);
    let mut out = Vec::new();
    let mut lo = p.n_min;
    while lo < p.n_max * 0.999 {
        let hi = (2.0 * lo).min(p.n_max);
        let (psd, df) = if hi <= 0.5 { (&pc, dfc) } else { (&pf, dff) };
        let (meas, a, b) = band_power(psd, df, lo, hi);
        let expected = iso_gd_integral(ref_class, a.max(p.n_min), b.min(p.n_max));
        out.push((lo, hi, meas / expected - 1.0));
        lo = hi;
    }
    out
}

#[test]
fn iso8608_welch_psd_matches_gd_in_every_octave_for_every_class() {
    type Bands = Vec<(f64, f64, f64)>;
    let results: Vec<(i32, Bands)> = std::thread::scope(|s| {
        let handles: Vec<_> = (1..=8)
            .map(|class| {
                s.spawn(move || {
                    let p = RoadParams {
                        kind: ProfileKind::Iso8608,
                        iso_class: class,
                        seed: 1000 + class,
                        ..RoadParams::default()
                    };
                    (class, iso_octave_errors(&p, class))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (class, bands) in &results {
        let worst = bands.iter().map(|b| b.2.abs()).fold(0.0, f64::max);
        let letter = (b'A' + (*class - 1) as u8) as char;
        println!("class {letter}: worst octave error {:.1} %", 100.0 * worst);
        for (lo, hi, e) in bands {
            println!("    {lo:8.4} .. {hi:8.4} cycle/m: {:+6.2} %", 100.0 * e);
            assert!(e.abs() < 0.20, "class {class}: band {lo}..{hi} off by {:.1} %", 100.0 * e);
        }
        assert_eq!(bands.len(), 11, "octaves 0.011..18 cycle/m (10 full + 1 partial)");
    }
}

/// The Welch comparison can fail: the class-C road read against class B's Gd is
/// 4 times too rough in every band.
#[test]
fn iso8608_welch_check_detects_wrong_level() {
    let p = RoadParams { kind: ProfileKind::Iso8608, iso_class: 3, ..RoadParams::default() };
    for (lo, hi, e) in iso_octave_errors(&p, 2) {
        assert!(e > 2.0, "band {lo}..{hi}: error {e} should be near +300 %");
    }
}

#[test]
fn iso8608_variance_is_integral_of_gd() {
    // Σ A_i²/2 = ∫ Gd dn over [n_min, n_max] by construction (exact bin powers).
    let p = params(ProfileKind::Iso8608);
    let prof = Profile::new(&p).unwrap();
    let Shape::Iso { comps, .. } = &prof.shape else { panic!() };
    let var: f64 = comps.iter().map(|c| c.amp * c.amp / 2.0).sum();
    let expected = iso_gd_integral(3, p.n_min, p.n_max);
    assert!((var / expected - 1.0).abs() < 1e-12, "{var} vs {expected}");
    assert_eq!(comps.len(), 684);
    assert!(comps.iter().all(|c| c.k / TAU >= p.n_min && c.k / TAU <= p.n_max));
}

#[test]
fn iso8608_gd0_and_psd_values() {
    let expected = [16e-6, 64e-6, 256e-6, 1024e-6, 4096e-6, 16384e-6, 65536e-6, 262144e-6];
    for (k, e) in expected.iter().enumerate() {
        let g = iso8608_gd0(k as i32 + 1);
        assert!((g / e - 1.0).abs() < 1e-15);
        assert!((iso8608_psd(k as i32 + 1, 0.1) / e - 1.0).abs() < 1e-15);
        assert!((iso8608_psd(k as i32 + 1, 1.0) / (e / 100.0) - 1.0).abs() < 1e-15);
    }
    assert!(iso8608_gd0(0).is_nan() && iso8608_gd0(9).is_nan());
    assert!(iso8608_psd(3, 0.0).is_nan());
}

#[test]
fn random_profiles_deterministic_per_seed() {
    for kind in [ProfileKind::Iso8608, ProfileKind::BandRandom] {
        let a = Profile::new(&RoadParams { seed: 7, ..params(kind) }).unwrap();
        let b = Profile::new(&RoadParams { seed: 7, ..params(kind) }).unwrap();
        let c = Profile::new(&RoadParams { seed: 8, ..params(kind) }).unwrap();
        let mut differ = 0;
        for i in 0..200 {
            let t = 0.0137 * i as f64 + 0.001;
            let (sa, sb, sc) = (a.sample(t), b.sample(t), c.sample(t));
            for (u, v) in [(sa.y, sb.y), (sa.y_dot, sb.y_dot), (sa.y_ddot, sb.y_ddot)] {
                assert_eq!(u.to_bits(), v.to_bits(), "{kind:?} not bit-identical at t = {t}");
            }
            if (sa.y - sc.y).abs() > 1e-6 * sa.y.abs().max(1e-9) {
                differ += 1;
            }
        }
        assert!(differ > 190, "{kind:?}: seeds 7 and 8 give the same signal ({differ} of 200 differ)");
        // A clone (what FMU get/set state copies) samples identically.
        let a2 = a.clone();
        assert_eq!(a2.sample(3.3).y.to_bits(), a.sample(3.3).y.to_bits());
    }
    let p = Profile::new(&params(ProfileKind::Iso8608)).unwrap();
    assert_eq!(p.sample(0.0).y, 0.0, "the road starts at y = 0");
}

/// The documented seed mapping, recomputed from the raw ChaCha20 stream: seed as
/// u32 → seed_from_u64; per bin, jitter then phase, each (u64 >> 11)·2⁻⁵³.
#[test]
fn seed_mapping_is_the_documented_one() {
    for seed in [1, -5] {
        let p = RoadParams { seed, ..params(ProfileKind::Iso8608) };
        let prof = Profile::new(&p).unwrap();
        let Shape::Iso { comps, .. } = &prof.shape else { panic!() };
        let mut rng = ChaCha20Rng::seed_from_u64(seed as u32 as u64);
        let n = comps.len() as f64;
        for (i, c) in comps.iter().enumerate().take(3) {
            let u1 = (rng.next_u64() >> 11) as f64 / 9007199254740992.0;
            let u2 = (rng.next_u64() >> 11) as f64 / 9007199254740992.0;
            let lo = p.n_min * (p.n_max / p.n_min).powf(i as f64 / n);
            let hi = p.n_min * (p.n_max / p.n_min).powf((i + 1) as f64 / n);
            assert!((c.k / TAU - (lo + u1 * (hi - lo))).abs() < 1e-14, "bin {i} frequency");
            assert!((c.phase - TAU * u2).abs() < 1e-15, "bin {i} phase");
        }
    }
}

/// Absolute rounding-error bounds (of y, of y_dot) of one evaluation at t.
type Rounding<'a> = &'a dyn Fn(f64, &Sample) -> (f64, f64);

/// y_dot against the central difference of y, y_ddot against that of y_dot.
/// Tolerance: the truncation bound h²/6·sup|third derivative| (b3 for y, b4 for
/// y_dot), plus rounding: of each evaluation (`round`) and of t ± h itself
/// (≤ eps·|t|, times the derivative), with a safety factor 2 on rounding and 1 %
/// on truncation (for a pure sine the truncation error reaches its bound at the
/// peaks).
fn check_derivatives(prof: &Profile, times: &[f64], h: f64, b3: f64, b4: f64, round: Rounding) {
    let eps = f64::EPSILON;
    let mut worst: (f64, f64) = (0.0, 0.0);
    for &t in times {
        let s = prof.sample(t);
        let (p, m) = (prof.sample(t + h), prof.sample(t - h));
        let (dy, dv) = round(t, &s);
        let fd1 = (p.y - m.y) / (2.0 * h);
        let tol1 = 1.01 * h * h / 6.0 * b3 + 2.0 * (dy + s.y_dot.abs() * eps * t.abs()) / h;
        assert!((fd1 - s.y_dot).abs() <= tol1, "t = {t}: FD(y) = {fd1}, y_dot = {}, tol {tol1}", s.y_dot);
        let fd2 = (p.y_dot - m.y_dot) / (2.0 * h);
        let tol2 = 1.01 * h * h / 6.0 * b4 + 2.0 * (dv + s.y_ddot.abs() * eps * t.abs()) / h;
        assert!((fd2 - s.y_ddot).abs() <= tol2, "t = {t}: FD(y_dot) = {fd2}, y_ddot = {}, tol {tol2}", s.y_ddot);
        worst.0 = worst.0.max((fd1 - s.y_dot).abs() / tol1);
        worst.1 = worst.1.max((fd2 - s.y_ddot).abs() / tol2);
    }
    println!("    worst |FD - exact| / tolerance: y_dot {:.2}, y_ddot {:.2}", worst.0, worst.1);
}

/// Sums of |A|·k^3 and |A|·k^4 (bounds of the third derivatives) at `rate`.
fn comp_bounds(comps: &[Component], rate: f64) -> (f64, f64) {
    let b3 = comps.iter().map(|c| c.amp * (c.k * rate).powi(3)).sum();
    let b4 = comps.iter().map(|c| c.amp * (c.k * rate).powi(4)).sum();
    (b3, b4)
}

/// Rounding of Σ a_i·cos(θ_i): each θ_i = k_i·u + φ_i carries ≤ 2 eps·|θ_i|, plus
/// the summation.
fn comp_rounding(comps: &[Component], u: f64, amp: impl Fn(&Component) -> f64) -> f64 {
    let eps = f64::EPSILON;
    let n = comps.len() as f64;
    comps.iter().map(|c| amp(c) * eps * (2.0 * (c.k * u).abs() + 2.0 * c.phase + 4.0 + n)).sum()
}

#[test]
fn iso8608_derivatives_match_central_differences() {
    let prof = Profile::new(&params(ProfileKind::Iso8608)).unwrap();
    let Shape::Iso { comps, .. } = &prof.shape else { panic!() };
    let (b3, b4) = comp_bounds(comps, prof.speed());
    let v = prof.speed();
    let round =
        |t: f64, _: &Sample| (comp_rounding(comps, v * t, |c| c.amp), comp_rounding(comps, v * t, |c| c.amp * c.k * v));
    let times: Vec<f64> = (0..300).map(|i| 0.0331 * i as f64 + 0.0007).collect();
    check_derivatives(&prof, &times, 1e-6, b3, b4, &round);
    // and far down the road (x = 50 km), where the phases carry ~1e-9 rad
    let far: Vec<f64> = (0..20).map(|i| 6000.0 + 0.1 * i as f64).collect();
    check_derivatives(&prof, &far, 1e-5, b3, b4, &round);
}

#[test]
fn bump_height_and_length_exact() {
    let p = params(ProfileKind::Bump);
    let prof = Profile::new(&p).unwrap();
    let v = p.speed;
    // Apex at x = L/2: exactly h.
    let apex = prof.sample((p.bump_distance + p.bump_length / 2.0) / v);
    assert!((apex.y - p.bump_height).abs() <= 1e-15 * p.bump_height, "apex {}", apex.y);
    assert!(apex.y_dot.abs() < 1e-12);
    // Never above h.
    for i in 0..=20000 {
        let s = prof.sample(0.25 * i as f64 / 20000.0);
        assert!(s.y <= p.bump_height && s.y >= 0.0);
    }
    // Zero before and after, non-zero just inside: the support is [0, L] exactly.
    let start = 1.0;
    let q = RoadParams { bump_distance: start, ..p.clone() };
    let prof = Profile::new(&q).unwrap();
    let t_in = |s: f64| (start + s) / v;
    for s in [-1.0, -1e-3, -1e-9, q.bump_length + 1e-9, q.bump_length + 1e-3, 10.0] {
        let r = prof.sample(t_in(s));
        assert_eq!((r.y, r.y_dot, r.y_ddot), (0.0, 0.0, 0.0), "s = {s}");
    }
    for s in [1e-6, 1e-3, 0.5, q.bump_length - 1e-3, q.bump_length - 1e-6] {
        assert!(prof.sample(t_in(s)).y > 0.0, "s = {s}");
    }
    // Lafarge §4.1-4.2: up in 0-0.1 s, down in 0.1-0.2 s at 30 km/h.
    let prof = Profile::new(&p).unwrap();
    assert!((p.bump_length / v - 0.2).abs() < 1e-15);
    let dt = 1e-5;
    let ts: Vec<f64> = (0..40000).map(|i| i as f64 * dt).filter(|&t| prof.sample(t).y > 0.0).collect();
    let (first, last) = (ts[0], ts[ts.len() - 1]);
    assert!(first <= dt && (last - 0.2).abs() <= dt, "support {first}..{last} s");
    let t_max =
        (0..40000).map(|i| i as f64 * dt).max_by(|a, b| prof.sample(*a).y.total_cmp(&prof.sample(*b).y)).unwrap();
    assert!((t_max - 0.1).abs() <= dt);
}

#[test]
fn bump_derivatives_analytic_and_consistent() {
    let p = params(ProfileKind::Bump);
    let prof = Profile::new(&p).unwrap();
    let g = TAU * p.speed / p.bump_length;
    let h = p.bump_height;
    // Peak acceleration h/2·(2πv/L)² at the ends and −that at the apex.
    let end = prof.sample(0.0);
    assert!((end.y_ddot - h / 2.0 * g * g).abs() < 1e-12 * end.y_ddot);
    let apex = prof.sample(0.1);
    assert!((apex.y_ddot + h / 2.0 * g * g).abs() < 1e-9 * end.y_ddot);
    let times: Vec<f64> = (1..199).map(|i| i as f64 * 1e-3 + 3e-5).collect();
    let eps = f64::EPSILON;
    let round = |t: f64, _: &Sample| {
        let u = 1.0 + p.speed * t.abs() / p.bump_length;
        (16.0 * eps * h * u, 16.0 * eps * h * g * u)
    };
    check_derivatives(&prof, &times, 1e-6, h / 2.0 * g.powi(3), h / 2.0 * g.powi(4), &round);
}

#[test]
fn flat_is_zero() {
    let prof = Profile::new(&params(ProfileKind::Flat)).unwrap();
    let s = prof.sample(12.3);
    assert_eq!((s.y, s.y_dot, s.y_ddot), (0.0, 0.0, 0.0));
    assert!((s.distance - 12.3 * DEFAULT_SPEED).abs() < 1e-12);
}

#[test]
fn harmonic_amplitudes_exact() {
    let p = params(ProfileKind::Harmonic);
    let prof = Profile::new(&p).unwrap();
    let w = TAU * p.frequency;
    let disp = p.amplitude / (w * w);
    let t_peak = 1.0 / (4.0 * p.frequency);
    let s = prof.sample(t_peak);
    assert_eq!(s.y_ddot, p.amplitude, "acceleration amplitude");
    assert!((s.y + disp).abs() <= 1e-15 * disp, "displacement amplitude {} vs {disp}", -s.y);
    assert!(s.y_dot.abs() < 1e-15 * p.amplitude / w * 1e3);
    let mut max_a: f64 = 0.0;
    let mut max_y: f64 = 0.0;
    for i in 0..100_000 {
        let t = i as f64 * 1.1e-6;
        let s = prof.sample(t);
        max_a = max_a.max(s.y_ddot.abs());
        max_y = max_y.max(s.y.abs());
        assert!((s.y * w * w + s.y_ddot).abs() < 1e-12 * p.amplitude);
    }
    assert!(max_a <= p.amplitude && max_a > p.amplitude * (1.0 - 1e-6));
    assert!(max_y <= disp * (1.0 + 1e-15) && max_y > disp * (1.0 - 1e-6));
    let times: Vec<f64> = (0..100).map(|i| i as f64 * 1.37e-3).collect();
    let a = p.amplitude;
    let eps = f64::EPSILON;
    let round = |t: f64, _: &Sample| {
        let u = 8.0 * eps * (1.0 + w * t.abs());
        (u * a / (w * w), u * a / w)
    };
    check_derivatives(&prof, &times, 1e-6, a * w, a * w * w, &round);
}

/// Independent reference: C(z), S(z) by composite 16-point Gauss–Legendre
/// quadrature of cos(πt²/2), sin(πt²/2), 1000 panels on [0, z].
pub(super) fn fresnel_quadrature(z: f64) -> (f64, f64) {
    // Nodes/weights by Newton iteration on Legendre P16.
    let n = 16;
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                weights[i] = 2.0 / ((1.0 - x * x) * dp * dp);
                break;
            }
        }
        nodes[i] = x;
    }
    // Few panels (GL16 is exact to ~1e-20 for a phase change of 1.6 rad per
    // panel) and compensated summation, so that the reference has ~1e-16 error.
    let panels = ((z * 10.0).ceil() as usize).max(1);
    let hh = z / panels as f64;
    let (mut c, mut s, mut cc, mut sc) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let kahan = |sum: &mut f64, comp: &mut f64, v: f64| {
        let y = v - *comp;
        let t = *sum + y;
        *comp = (t - *sum) - y;
        *sum = t;
    };
    for j in 0..panels {
        let mid = (j as f64 + 0.5) * hh;
        let (mut pc, mut ps) = (0.0, 0.0);
        for i in 0..n {
            let t = mid + 0.5 * hh * nodes[i];
            let (sn, cs) = (FRAC_PI_2 * t * t).sin_cos();
            pc += weights[i] * cs;
            ps += weights[i] * sn;
        }
        kahan(&mut c, &mut cc, pc);
        kahan(&mut s, &mut sc, ps);
    }
    (c * 0.5 * hh, s * 0.5 * hh)
}

#[test]
fn fresnel_against_quadrature_and_across_methods() {
    // C and S rebuilt from f, g against quadrature, z in [0, 8].
    // Tolerance 1e-15 + 1e-16·πz²/2: both the reference and the rebuild of C, S
    // from f, g take sin/cos of πz²/2 (up to 100 rad, rounding eps·πz²/2 each).
    let mut worst: f64 = 0.0;
    for i in 0..=160 {
        let z = i as f64 * 0.05;
        let tol = 1e-15 + 1e-16 * FRAC_PI_2 * z * z;
        let (f, g, _) = fresnel_aux(z);
        let (sa, ca) = (FRAC_PI_2 * z * z).sin_cos();
        let c = 0.5 + f * sa - g * ca;
        let s = 0.5 - f * ca - g * sa;
        let (cq, sq) = fresnel_quadrature(z);
        let e = (c - cq).abs().max((s - sq).abs());
        assert!(e < tol, "z = {z}: C {c} vs {cq}, S {s} vs {sq}");
        worst = worst.max(e / tol);
    }
    println!("Fresnel C, S vs quadrature: worst error / tolerance {worst:.2}");
    // Known values C(1), S(1) (A&S Table 7.7).
    let (cq, sq) = fresnel_quadrature(1.0);
    assert!((cq - 0.779_893_400_376_822_8).abs() < 1e-15 && (sq - 0.438_259_147_390_354_8).abs() < 1e-15);
    // Method overlaps: series vs continued fraction near 1.5, CF vs asymptotic
    // from 5.5 to 12 (the asymptotic series alone is good to 1e-14 from z = 4.5).
    for z in [1.2, 1.4, 1.5, 1.6] {
        let (c, s) = fresnel_cs_series(z);
        let (sa, ca) = (FRAC_PI_2 * z * z).sin_cos();
        let f = (0.5 - s) * ca - (0.5 - c) * sa;
        let g = (0.5 - c) * ca + (0.5 - s) * sa;
        let (fc, gc) = fresnel_fg_cf(z);
        // absolute: g is small here and the series form of g cancels (0.5 − C, 0.5 − S)
        assert!((f - fc).abs() < 2e-15 && (g - gc).abs() < 2e-15, "z = {z}: {f} {fc} {g} {gc}");
    }
    // (g relative to g: the CF gives g + i·f with absolute precision ~eps·f and
    // g/f ~ 1/(πz²), so its g is good to ~eps·πz² relative, 1e-14 at z = 12.)
    for i in 0..=26 {
        let z = Z_ASYMPTOTIC + 0.25 * i as f64;
        let (fa, ga, ha) = fresnel_fgh_asymptotic(z);
        let (fc, gc) = fresnel_fg_cf(z);
        assert!((fa - fc).abs() < 2e-15 * fa, "z = {z}: f {fa} vs {fc}");
        assert!((ga - gc).abs() < 2e-14 * ga, "z = {z}: g {ga} vs {gc}");
        let hc = FRAC_1_PI - z * fc;
        assert!((ha - hc).abs() < 1e-15, "z = {z}: h {ha} vs {hc}");
    }
    // f' = −πz g and g' = πz f − 1 (A&S), by central differences.
    for i in 0..200 {
        let z = 0.013 + 0.071 * i as f64;
        let d = 1e-5;
        let (fp, gp, _) = fresnel_aux(z + d);
        let (fm, gm, _) = fresnel_aux(z - d);
        let (f, g, _) = fresnel_aux(z);
        assert!(((fp - fm) / (2.0 * d) + PI * z * g).abs() < 1e-8, "f' at {z}");
        assert!(((gp - gm) / (2.0 * d) - (PI * z * f - 1.0)).abs() < 1e-8, "g' at {z}");
    }
    // Reflection for negative z is continuous through 0 and obeys the same ODEs.
    for z in [-3.0, -1.0, -0.2, -1e-9] {
        let d = 1e-6;
        let (fp, _, hp) = fresnel_aux_signed(z + d);
        let (fm, _, hm) = fresnel_aux_signed(z - d);
        let (f, g, _) = fresnel_aux_signed(z);
        assert!(((fp - fm) / (2.0 * d) + PI * z * g).abs() < 1e-7, "f' at {z}");
        // h' = −f − z f' = −f + πz² g
        assert!(((hp - hm) / (2.0 * d) - (-f + PI * z * z * g)).abs() < 1e-7, "h' at {z}");
    }
}

fn chirp_bounds(p: &RoadParams) -> (f64, f64) {
    let fmax = p.f_start.max(p.f_stop);
    let k = (p.f_stop - p.f_start) / p.sweep_time;
    let w = TAU * fmax;
    (p.amplitude * w, p.amplitude * (w * w + TAU * k.abs()))
}

fn chirp_cases() -> Vec<RoadParams> {
    let base = params(ProfileKind::Chirp);
    vec![
        base.clone(),
        RoadParams { f_start: 5.0, f_stop: 150.0, sweep_time: 3.0, amplitude: 0.6, ..base.clone() },
        RoadParams { f_start: 200.0, f_stop: 10.0, sweep_time: 5.0, ..base.clone() },
        RoadParams { f_start: 100.0, f_stop: 100.5, sweep_time: 10.0, ..base.clone() },
        RoadParams { f_start: 40.0, f_stop: 40.0, sweep_time: 1.0, ..base },
    ]
}

#[test]
fn chirp_derivatives_match_central_differences() {
    for p in chirp_cases() {
        let prof = Profile::new(&p).unwrap();
        let (b3, b4) = chirp_bounds(&p);
        let t_end = p.sweep_time * 1.2;
        let mut times: Vec<f64> = (0..2000).map(|i| t_end * (i as f64 + 0.5) / 2000.0).collect();
        times.extend([1e-5, 2e-5, p.sweep_time - 1e-4, p.sweep_time + 1e-4]);
        // Rounding: relative eps·|φ| in the oscillating terms, scaled by the local
        // amplitudes (the local frequency is at least sqrt|k|, the Fresnel scale).
        let k = (p.f_stop - p.f_start) / p.sweep_time;
        let Shape::Chirp(c) = &prof.shape else { panic!() };
        let eps = f64::EPSILON;
        let round = |t: f64, s: &Sample| {
            let nu = if t > p.sweep_time { p.f_stop } else { p.f_start + k * t };
            let w = TAU * nu.abs().max(k.abs().sqrt());
            let phi = c.phase(t.min(p.sweep_time)).abs() + TAU * p.f_stop * (t - p.sweep_time).max(0.0);
            let r = 64.0 * eps * (1.0 + phi);
            let consts = c.dy.abs() + c.dv.abs() * (t - p.sweep_time).abs();
            (
                r * (s.y.abs() + s.y_dot.abs() / w + p.amplitude / (w * w)) + 4.0 * eps * consts,
                r * (s.y_dot.abs() + p.amplitude / w) + 4.0 * eps * c.dv.abs(),
            )
        };
        println!("  chirp {} -> {} Hz in {} s:", p.f_start, p.f_stop, p.sweep_time);
        check_derivatives(&prof, &times, 1e-6, b3, b4, &round);
    }
}

#[test]
fn chirp_continuous_at_switches_and_end() {
    for p in chirp_cases() {
        let prof = Profile::new(&p).unwrap();
        let k = (p.f_stop - p.f_start) / p.sweep_time;
        let mut points = vec![p.sweep_time];
        if k != 0.0 {
            for z in [Z_SERIES, Z_ASYMPTOTIC] {
                // ν(t) = z·sqrt(|k|/2)
                let t = (z * (k.abs() / 2.0).sqrt() - p.f_start) / k;
                if t > 0.0 && t < p.sweep_time {
                    points.push(t);
                }
            }
        }
        let Shape::Chirp(c) = &prof.shape else { panic!() };
        for t in points {
            let (a, b) = (prof.sample(t * (1.0 - 1e-15)), prof.sample(t * (1.0 + 1e-15)));
            let dt = 2e-15 * t;
            // rounding scale: eps·|φ| relative on the local amplitudes
            let nu = (p.f_start + k * t).abs().max(k.abs().sqrt()).max(1e-3);
            let w = TAU * nu;
            let r = 64.0 * f64::EPSILON * (1.0 + c.phase(t).abs());
            let (ya, va) = (p.amplitude / (w * w), p.amplitude / w);
            assert!((a.y - b.y).abs() <= r * ya + 2.0 * a.y_dot.abs() * dt, "y jumps at {t}: {} {}", a.y, b.y);
            assert!(
                (a.y_dot - b.y_dot).abs() <= r * va + 2.0 * p.amplitude * dt,
                "y_dot jumps at {t}: {} {}",
                a.y_dot,
                b.y_dot
            );
            assert!((a.y_ddot - b.y_ddot).abs() <= r * p.amplitude + 2.0 * w * p.amplitude * dt, "y_ddot jumps at {t}");
        }
    }
}

#[test]
fn chirp_amplitude_frequency_and_no_drift() {
    let p = params(ProfileKind::Chirp);
    let prof = Profile::new(&p).unwrap();
    // Acceleration amplitude: never above `amplitude`, reached at the peaks.
    let mut max_a: f64 = 0.0;
    let n = 2_000_000;
    for i in 0..n {
        let t = 1.5 * p.sweep_time * i as f64 / n as f64;
        max_a = max_a.max(prof.sample(t).y_ddot.abs());
    }
    assert!(max_a <= p.amplitude && max_a > p.amplitude * (1.0 - 1e-4), "max {max_a}");
    // Instantaneous frequency at T/2 from zero crossings of y_ddot: for a
    // quadratic phase φ(b) − φ(a) = φ'((a+b)/2)·(b − a), so between two
    // consecutive zeros a, b the frequency at (a+b)/2 is 1/(2(b−a)).
    let zero = |mut lo: f64, mut hi: f64| {
        let f = |t: f64| prof.sample(t).y_ddot;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if (f(lo) > 0.0) == (f(mid) > 0.0) {
                lo = mid
            } else {
                hi = mid
            }
        }
        0.5 * (lo + hi)
    };
    let mid = p.sweep_time / 2.0;
    let step = 1e-4;
    let mut zeros = Vec::new();
    let mut t = mid - 0.02;
    while t < mid + 0.02 {
        if (prof.sample(t).y_ddot > 0.0) != (prof.sample(t + step).y_ddot > 0.0) {
            zeros.push(zero(t, t + step));
        }
        t += step;
    }
    let pts: Vec<(f64, f64)> = zeros.windows(2).map(|w| (0.5 * (w[0] + w[1]), 0.5 / (w[1] - w[0]))).collect();
    let i = pts.iter().position(|q| q.0 > mid).unwrap();
    let (a, b) = (pts[i - 1], pts[i]);
    let f_mid = a.1 + (b.1 - a.1) * (mid - a.0) / (b.0 - a.0);
    let expected = 0.5 * (p.f_start + p.f_stop);
    println!("chirp: frequency at T/2 {f_mid} Hz (expected {expected})");
    assert!((f_mid / expected - 1.0).abs() < 1e-6, "f(T/2) = {f_mid}");
    // No drift: in the hold phase the motion is the zero-mean harmonic at f_stop,
    // its mean over whole periods is zero, and it stays bounded for long times.
    let w1 = TAU * p.f_stop;
    let period = 1.0 / p.f_stop;
    for t0 in [p.sweep_time + 0.5, 1e3, 1e5] {
        let m = 64;
        let mean: f64 = (0..m).map(|j| prof.sample(t0 + period * j as f64 / m as f64).y).sum::<f64>() / m as f64;
        assert!(mean.abs() < 1e-6 * p.amplitude / (w1 * w1), "mean y {mean} at {t0}");
        let s = prof.sample(t0);
        assert!(s.y.abs() <= p.amplitude / (w1 * w1) * (1.0 + 1e-9));
    }
    // During the sweep the displacement is bounded by its start-up value and the
    // velocity offset ΔV is tiny.
    let Shape::Chirp(c) = &prof.shape else { panic!() };
    assert!(c.dv.abs() < 1e-4 * p.amplitude / w1, "ΔV = {}", c.dv);
    let s0 = prof.sample(0.0);
    println!("chirp start: y(0) = {} m, y_dot(0) = {} m/s, ΔV = {} m/s", s0.y, s0.y_dot, c.dv);
    let k = p.f_stop / p.sweep_time;
    assert!((s0.y_dot + p.amplitude / (2.0 * (2.0 * k).sqrt())).abs() < 1e-6);
    assert!((s0.y - p.amplitude / (TAU * k)).abs() < 1e-5);
}

#[test]
fn band_random_rms_psd_and_integrals() {
    let p = params(ProfileKind::BandRandom);
    let prof = Profile::new(&p).unwrap();
    assert_eq!(prof.n_components(), 600);
    // One record, 4000 s at 50 Hz (> 2·f_high: no aliasing of the lines, and the
    // mean of a² over the samples is that of the continuous signal).
    let fs = 50.0;
    let rec: Vec<Sample> = (0..200_000).map(|i| prof.sample(i as f64 / fs)).collect();
    let acc: Vec<f64> = rec.iter().map(|s| s.y_ddot).collect();
    // RMS of y_ddot over the first 600 s.
    let rms = (acc[..30_000].iter().map(|a| a * a).sum::<f64>() / 30_000.0).sqrt();
    println!("band_random: RMS over 600 s {rms} (target {})", p.band_rms);
    assert!((rms / p.band_rms - 1.0).abs() < 0.02, "rms {rms}");
    let rms_all = (acc.iter().map(|a| a * a).sum::<f64>() / acc.len() as f64).sqrt();
    println!("band_random: RMS over 4000 s {rms_all}");
    // Welch PSD: flat in 0.5 Hz bands inside the band, small outside.
    let (psd, df) = welch(&acc, fs, 2048);
    let level = p.band_rms.powi(2) / (p.band_f_high - p.band_f_low);
    let mut worst: f64 = 0.0;
    let mut lo = 1.0;
    while lo < 12.0 - 1e-9 {
        let (pw, a, b) = band_power(&psd, df, lo, lo + 0.5);
        let e = pw / (level * (b - a)) - 1.0;
        worst = worst.max(e.abs());
        lo += 0.5;
    }
    println!("band_random: worst 0.5 Hz band deviation from flat {:.2} %", 100.0 * worst);
    assert!(worst < 0.10);
    let outside_max = psd
        .iter()
        .enumerate()
        .filter(|(k, _)| {
            // (bins 0..3: the Hann main lobe of the per-segment mean removal)
            let f = *k as f64 * df;
            (*k >= 4 && f < 0.3) || f > 13.0
        })
        .map(|(_, v)| *v)
        .fold(0.0, f64::max);
    println!("band_random: max PSD outside the band {:.2e} of the in-band level", outside_max / level);
    assert!(outside_max < 1e-3 * level);
    // y_dot, y: exact integrals (central differences) and zero mean.
    let Shape::BandRandom { comps, .. } = &prof.shape else { panic!() };
    let b3: f64 = comps.iter().map(|c| c.amp * c.k).sum();
    let b4: f64 = comps.iter().map(|c| c.amp * c.k * c.k).sum();
    let times: Vec<f64> = (0..200).map(|i| 0.731 * i as f64 + 0.01).collect();
    let round = |t: f64, _: &Sample| {
        (comp_rounding(comps, t, |c| c.amp / (c.k * c.k)), comp_rounding(comps, t, |c| c.amp / c.k))
    };
    check_derivatives(&prof, &times, 1e-5, b3, b4, &round);
    let ys: Vec<f64> = rec.iter().map(|s| s.y).collect();
    let mean = ys.iter().sum::<f64>() / ys.len() as f64;
    let rms_y = (ys.iter().map(|y| y * y).sum::<f64>() / ys.len() as f64).sqrt();
    assert!(mean.abs() < 0.05 * rms_y, "mean y {mean}, rms {rms_y}");
}

#[test]
fn band_random_rms_within_2_percent_for_several_seeds() {
    for seed in [1, 2, 3, 42, -7] {
        let p = RoadParams { seed, ..params(ProfileKind::BandRandom) };
        let prof = Profile::new(&p).unwrap();
        let n = 30_000; // 600 s at 50 Hz
        let ms = (0..n).map(|i| prof.sample(i as f64 / 50.0).y_ddot.powi(2)).sum::<f64>() / n as f64;
        println!("band_random seed {seed}: RMS over 600 s {:.4}", ms.sqrt());
        assert!((ms.sqrt() / p.band_rms - 1.0).abs() < 0.02);
    }
}

#[test]
fn table_spline_reproduces_smoothstep_and_is_consistent() {
    // A clamped cubic spline reproduces any cubic with the same end slopes: the
    // smoothstep p(t) = 3t² − 2t³ on [0, 1] has p'(0) = p'(1) = 0.
    let rows: Vec<(f64, f64)> =
        [0.0, 0.1, 0.25, 0.3, 0.55, 0.8, 0.9, 1.0].iter().map(|&t| (t, 3.0 * t * t - 2.0 * t * t * t)).collect();
    let p = RoadParams { kind: ProfileKind::Table, table: rows, ..RoadParams::default() };
    let prof = Profile::new(&p).unwrap();
    for i in 0..=1000 {
        let t = i as f64 / 1000.0;
        let s = prof.sample(t);
        let (y, yd, ydd) = (3.0 * t * t - 2.0 * t.powi(3), 6.0 * t - 6.0 * t * t, 6.0 - 12.0 * t);
        assert!((s.y - y).abs() < 1e-14 && (s.y_dot - yd).abs() < 1e-13, "t = {t}");
        if t > 0.0 && t < 1.0 {
            assert!((s.y_ddot - ydd).abs() < 1e-12, "t = {t}: {} vs {ydd}", s.y_ddot);
        }
    }
    // Held outside, with zero velocity and acceleration.
    for t in [-1.0, 1.0, 2.5] {
        let s = prof.sample(t);
        assert_eq!((s.y_dot, s.y_ddot), (0.0, 0.0));
        assert_eq!(s.y, if t < 0.0 { 0.0 } else { 1.0 });
    }
    // A record-like table: knots exact, derivatives consistent.
    let rows: Vec<(f64, f64)> = (0..200)
        .map(|i| {
            let t = 0.01 * i as f64 + 0.002 * ((i * 7) % 5) as f64;
            (t, 0.01 * (5.0 * t).sin() + 0.003 * (17.0 * t).cos())
        })
        .collect();
    let prof = Profile::new(&RoadParams { table: rows.clone(), ..p }).unwrap();
    for &(t, y) in &rows {
        assert!((prof.sample(t).y - y).abs() < 1e-15);
    }
    let Shape::Table(s) = &prof.shape else { panic!() };
    // y''' is piecewise constant: bound by the largest jump in m over h.
    let b3 = s.m.windows(2).zip(s.t.windows(2)).map(|(m, t)| ((m[1] - m[0]) / (t[1] - t[0])).abs()).fold(0.0, f64::max);
    let times: Vec<f64> = (0..300).map(|i| 0.0066 * i as f64 + 0.0031).filter(|t| *t < 1.99).collect();
    // FD(y) − y_dot ≤ h²/6·max|y'''|. y_dot is piecewise quadratic, so FD(y_dot)
    // is exact inside an interval and off by at most h·|jump of y'''| ≤ 2h·b3
    // across a knot: pass b4 = 12·b3/h so that h²/6·b4 = 2h·b3.
    let h = 1e-7;
    let eps = f64::EPSILON;
    let y_max = s.y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let v_max =
        s.y.windows(2).zip(s.t.windows(2)).map(|(y, t)| ((y[1] - y[0]) / (t[1] - t[0])).abs()).fold(0.0, f64::max);
    let round = |_: f64, _: &Sample| (32.0 * eps * y_max, 32.0 * eps * 3.0 * v_max);
    check_derivatives(&prof, &times, h, b3, 12.0 * b3 / h, &round);
}

#[test]
fn errors_name_the_parameter() {
    let d = RoadParams::default();
    let cases: Vec<(RoadParams, &str)> = vec![
        (RoadParams { speed: -1.0, ..d.clone() }, "speed"),
        (RoadParams { speed: f64::NAN, ..d.clone() }, "speed"),
        (RoadParams { bump_length: -1.0, ..d.clone() }, "bump_length = -1 m must be > 0"),
        (RoadParams { bump_length: 0.0, ..d.clone() }, "bump_length"),
        (RoadParams { bump_distance: -2.0, ..d.clone() }, "bump_distance"),
        (RoadParams { bump_height: f64::INFINITY, ..d.clone() }, "bump_height"),
        (RoadParams { iso_class: 0, ..params(ProfileKind::Iso8608) }, "iso_class = 0 must be 1..8"),
        (RoadParams { iso_class: 9, ..params(ProfileKind::Iso8608) }, "iso_class"),
        (RoadParams { n_min: 3.0, n_max: 2.0, ..params(ProfileKind::Iso8608) }, "n_min = 3 cycle/m must be < n_max"),
        (RoadParams { n_min: 0.0, ..params(ProfileKind::Iso8608) }, "n_min"),
        (RoadParams { n_max: f64::NAN, ..params(ProfileKind::Iso8608) }, "n_max"),
        (RoadParams { n_min: 1e-6, ..params(ProfileKind::Iso8608) }, "octaves; at most 16"),
        (RoadParams { frequency: 0.0, ..params(ProfileKind::Harmonic) }, "frequency"),
        (RoadParams { amplitude: -1.0, ..params(ProfileKind::Harmonic) }, "amplitude"),
        (RoadParams { f_start: -1.0, ..params(ProfileKind::Chirp) }, "f_start"),
        (RoadParams { f_stop: 0.0, ..params(ProfileKind::Chirp) }, "f_stop"),
        (RoadParams { sweep_time: 0.0, ..params(ProfileKind::Chirp) }, "sweep_time"),
        (RoadParams { band_f_low: 0.0, ..params(ProfileKind::BandRandom) }, "band_f_low"),
        (
            RoadParams { band_f_low: 13.0, ..params(ProfileKind::BandRandom) },
            "band_f_low = 13 Hz must be < band_f_high",
        ),
        (RoadParams { band_rms: -0.1, ..params(ProfileKind::BandRandom) }, "band_rms"),
        (RoadParams { table: vec![(0.0, 0.0)], ..params(ProfileKind::Table) }, "table has 1 rows"),
        (RoadParams { table: vec![], ..params(ProfileKind::Table) }, "table has 0 rows"),
        (
            RoadParams { table: vec![(0.0, 0.0), (0.0, 1.0)], ..params(ProfileKind::Table) },
            "table row 2 time = 0 s must be >",
        ),
        (RoadParams { table: vec![(0.0, 0.0), (1.0, 1.0), (0.5, 1.0)], ..params(ProfileKind::Table) }, "table row 3"),
        (
            RoadParams { table: vec![(0.0, 0.0), (1.0, f64::NAN)], ..params(ProfileKind::Table) },
            "table row 2 (time = 1 s, y = NaN m) is not finite",
        ),
    ];
    for (p, needle) in cases {
        let e = Profile::new(&p).expect_err(needle).to_string();
        assert!(e.contains(needle), "{e:?} should contain {needle:?}");
    }
    // Unused parameters are not checked: a bump does not care about sweep_time.
    assert!(Profile::new(&RoadParams { sweep_time: -1.0, ..d.clone() }).is_ok());
    // Defaults of every kind but table are valid.
    for kind in ProfileKind::ALL {
        let r = Profile::new(&params(kind));
        assert_eq!(r.is_ok(), kind != ProfileKind::Table, "{kind:?}: {r:?}");
    }
}

/// A table_file that cannot be opened reaches the master as the unit's
/// TableError, the CSV reader's error beneath it, and the framework's
/// errors around it.
#[test]
fn a_missing_table_file_keeps_its_sources() {
    use crate::{Road, TableError};
    use fmu_builder::{instance::InstanceError, runner::RunnerError, ModelError, Runner};
    let mut r: Runner<Road> = Runner::new();
    r.set_enum("profile", "table").unwrap();
    r.set_string("table_file", "/nonexistent/table.csv").unwrap();
    let e = r.init(0.0).unwrap_err();
    let RunnerError::Instance(InstanceError::Model(ModelError::Other(unit))) = &e else { panic!("{e:?}") };
    let Some(TableError::Open { path, source }) = unit.downcast_ref::<TableError>() else { panic!("{unit:?}") };
    assert_eq!(path, "/nonexistent/table.csv");
    assert!(matches!(source.kind(), csv::ErrorKind::Io(io) if io.kind() == std::io::ErrorKind::NotFound), "{source}");
    assert_eq!(e.to_string(), format!("table_file '{path}': {source}"));
}

#[test]
fn kinds_map_to_fmi_values() {
    // The FMI enumeration (lib.rs) declares the same items in the same order.
    for k in ProfileKind::ALL {
        assert_eq!(<ProfileKind as fmu_builder::Enumeration>::fmi_value(k), k.fmi_value());
        assert_eq!(<ProfileKind as fmu_builder::Enumeration>::item_name(k), k.name());
    }
    for (i, k) in ProfileKind::ALL.iter().enumerate() {
        assert_eq!(k.fmi_value(), i as i32 + 1);
        assert_eq!(*k as usize - 1, i);
        assert_eq!(ProfileKind::from_index(i as i32 + 1), Some(*k));
        assert_eq!(ProfileKind::from_fmi(i as i32 + 1).unwrap(), *k);
    }
    assert!(ProfileKind::from_fmi(0).is_err() && ProfileKind::from_fmi(8).is_err());
    assert_eq!(ProfileKind::from_index(i32::MIN), None);
    let names: Vec<&str> = ProfileKind::ALL.iter().map(|k| k.name()).collect();
    assert_eq!(names, ["flat", "bump", "iso8608", "harmonic", "chirp", "band_random", "table"]);
    fn assert_traits<T: Clone + Send + Sync>() {}
    assert_traits::<Profile>();
}

/// The tiled sums (what `sample` returns for iso8608 and band_random) against
/// the direct sums of today's formulas (`sample_direct`), on 20,000 random times
/// over 60 s and 6000 s on: the largest error of y, y_dot, y_ddot stays
/// below 1e-9, 1e-7, 1e-5 of that signal's RMS (the bounds `table.rs` states),
/// for the point contact (the most high-frequency content) and the 0.2 m patch.
#[test]
fn tiled_sum_matches_the_direct_sum() {
    let mut rng = ChaCha20Rng::seed_from_u64(99);
    let cases = [
        params(ProfileKind::Iso8608),
        RoadParams { contact_length: 0.2, ..params(ProfileKind::Iso8608) },
        params(ProfileKind::BandRandom),
    ];
    for p in cases {
        let prof = Profile::new(&p).unwrap();
        let mut err = [0.0f64; 3];
        let mut sq = [0.0f64; 3];
        let n = 20_000;
        // Sorted, so that a tile is filled once for the samples that fall in it.
        let mut times: Vec<f64> =
            (0..n).map(|i| if i % 10 == 9 { 6000.0 + uniform(&mut rng) } else { 60.0 * uniform(&mut rng) }).collect();
        times.sort_by(f64::total_cmp);
        for &t in &times {
            let (a, b) = (prof.sample(t), prof.sample_direct(t));
            for (k, (u, w)) in [(a.y, b.y), (a.y_dot, b.y_dot), (a.y_ddot, b.y_ddot)].into_iter().enumerate() {
                err[k] = err[k].max((u - w).abs());
                sq[k] += w * w / n as f64;
            }
            assert_eq!(a.distance, b.distance);
        }
        let rel: Vec<f64> = (0..3).map(|k| err[k] / sq[k].sqrt()).collect();
        println!(
            "{} (patch {} m): max error / RMS: y {:.1e}, y_dot {:.1e}, y_ddot {:.1e}",
            p.kind.name(),
            p.contact_length,
            rel[0],
            rel[1],
            rel[2]
        );
        assert!(rel[0] < 1e-9 && rel[1] < 1e-7 && rel[2] < 1e-5, "{:?}: {rel:?}", p.kind);
    }
}

/// The tiled profile is a pure function of time: the same times evaluated in
/// another order (backwards, jumping between far tiles as a rollback or a
/// restored state would) give bit-identical samples.
#[test]
fn tiled_sum_does_not_depend_on_the_order_of_evaluation() {
    for kind in [ProfileKind::Iso8608, ProfileKind::BandRandom] {
        let a = Profile::new(&params(kind)).unwrap();
        let b = Profile::new(&params(kind)).unwrap();
        let times: Vec<f64> = (0..5000).map(|i| i as f64 * 1.3e-3).collect();
        let forward: Vec<Sample> = times.iter().map(|&t| a.sample(t)).collect();
        for (i, &t) in times.iter().enumerate().rev() {
            let _ = b.sample(1e4 - t);
            let _ = b.sample(-t);
            let s = b.sample(t);
            let f = &forward[i];
            assert_eq!(
                (s.y.to_bits(), s.y_dot.to_bits(), s.y_ddot.to_bits()),
                (f.y.to_bits(), f.y_dot.to_bits(), f.y_ddot.to_bits()),
                "{kind:?} at t = {t}"
            );
        }
    }
}

/// Timing report, not a check: `cargo test --release -- --ignored --nocapture evaluation_cost`.
#[test]
#[ignore]
fn evaluation_cost() {
    for kind in [ProfileKind::Iso8608, ProfileKind::BandRandom, ProfileKind::Chirp] {
        let prof = Profile::new(&params(kind)).unwrap();
        let n = 20_000;
        let t0 = std::time::Instant::now();
        let mut acc = 0.0;
        for i in 0..n {
            acc += prof.sample(i as f64 * 1e-3).y_ddot;
        }
        let us = t0.elapsed().as_secs_f64() / n as f64 * 1e6;
        let t0 = std::time::Instant::now();
        for i in 0..n {
            acc += prof.sample_direct(i as f64 * 1e-3).y_ddot;
        }
        let direct = t0.elapsed().as_secs_f64() / n as f64 * 1e6;
        println!(
            "{}: {} components, {us:.3} us per sample, {direct:.2} us by the direct sum ({acc:.3})",
            kind.name(),
            prof.n_components()
        );
        println!("  {}", prof.summary());
    }
}

/// A relative table_file is opened in the FMU's resources folder (where
/// `harness export-ssp` packs it), an absolute one where it is; a relative
/// name the folder lacks is reported with the folder.
#[test]
fn a_relative_table_file_is_read_from_the_resources_folder() {
    use crate::{Road, TableError};
    use fmu_builder::{instance::InstanceError, runner::RunnerError, ModelError, Runner};
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("steps.csv"), "time,y\n0,0\n1,0.02\n2,0.02\n").unwrap();
    let y_at = |resources: Option<&std::path::Path>, name: &str| -> Result<f64, RunnerError> {
        let mut r: Runner<Road> = Runner::new();
        if let Some(dir) = resources {
            r.set_resources(dir);
        }
        r.set_enum("profile", "table").unwrap();
        r.set_string("table_file", name).unwrap();
        r.init(0.0)?;
        r.step(1.0)?;
        Ok(r.get("y").unwrap())
    };
    // The spline passes through its rows: y(1) = 0.02, the table's value.
    let near = |y: f64| (y - 0.02).abs() < 1e-15;
    assert!(near(y_at(Some(dir.path()), "steps.csv").unwrap()));
    let abs = dir.path().join("steps.csv");
    assert!(near(y_at(None, abs.to_str().unwrap()).unwrap()));
    let other = tempfile::tempdir().unwrap();
    assert!(near(y_at(Some(other.path()), abs.to_str().unwrap()).unwrap()));
    let e = y_at(Some(other.path()), "steps.csv").unwrap_err();
    let RunnerError::Instance(InstanceError::Model(ModelError::Other(unit))) = &e else { panic!("{e:?}") };
    let Some(TableError::NotInResources { path, dir, source }) = unit.downcast_ref::<TableError>() else {
        panic!("{unit:?}")
    };
    assert_eq!((path.as_str(), dir.as_path()), ("steps.csv", other.path()));
    assert!(matches!(source.kind(), csv::ErrorKind::Io(io) if io.kind() == std::io::ErrorKind::NotFound), "{source}");
    assert_eq!(
        e.to_string(),
        format!(
            "table_file 'steps.csv', looked for in this FMU's resources folder {}: {source}",
            other.path().display()
        )
    );
}

fn table_of(p: &Profile) -> &SineTable {
    match &p.shape {
        Shape::Iso { table, .. } | Shape::BandRandom { table, .. } => table,
        _ => panic!("{:?} has no table", p.kind),
    }
}

/// The profile with tiles shared with no other: what a lone instance computes.
fn lone(p: &Profile) -> Profile {
    let mut q = p.clone();
    match &mut q.shape {
        Shape::Iso { table, .. } | Shape::BandRandom { table, .. } => *table = table.lone(),
        _ => panic!("{:?} has no table", p.kind),
    }
    q
}

fn bits(s: &Sample) -> (u64, u64, u64) {
    (s.y.to_bits(), s.y_dot.to_bits(), s.y_ddot.to_bits())
}

/// The tiled samples are bit for bit those of the road before the two-lane
/// fill and the shared tiles (commit 41a5dcd): FNV-1a of the bits of y,
/// y_dot, y_ddot at 20,000 times from −1 s, 7.3e-4 s apart, the hashes
/// computed by that commit's road. A change of the arithmetic that moves
/// one bit fails here; renew them only for a change meant to move them.
#[test]
fn tiled_samples_are_the_bits_of_before() {
    let cases = [
        (ProfileKind::Iso8608, 0.0, 0xb5be7713ffa06e7c_u64),
        (ProfileKind::Iso8608, 0.2, 0xbfa25cdf440ca148),
        (ProfileKind::BandRandom, 0.0, 0x61d2c20d1e32d061),
    ];
    for (kind, patch, expected) in cases {
        let p = Profile::new(&RoadParams { kind, contact_length: patch, ..RoadParams::default() }).unwrap();
        let mut h: u64 = 0xcbf29ce484222325;
        for i in 0..20000 {
            let s = p.sample(-1.0 + i as f64 * 7.3e-4);
            for x in [s.y, s.y_dot, s.y_ddot] {
                h = (h ^ x.to_bits()).wrapping_mul(0x100000001b3);
            }
        }
        assert_eq!(h, expected, "{kind:?}, patch {patch} m: {h:#018x}");
    }
}

/// The fill's two-lane arithmetic (SSE2 on x86-64, lane by lane elsewhere)
/// gives the nodes of one term at a time, bit for bit, in every band, for tiles near and far from the origin and
/// for every count of terms a band leaves over the groups of four (0-3).
#[test]
fn two_lane_fill_equals_one_term_at_a_time() {
    let cases = [
        params(ProfileKind::Iso8608),
        RoadParams { n_max: 17.3, seed: 5, ..params(ProfileKind::Iso8608) },
        params(ProfileKind::BandRandom),
        RoadParams { band_f_high: 12.47, ..params(ProfileKind::BandRandom) },
    ];
    let mut parities = std::collections::BTreeSet::new();
    for p in cases {
        let prof = Profile::new(&p).unwrap();
        let t = table_of(&prof);
        for band in 0..t.n_bands() {
            parities.insert(t.band_terms(band) % 4);
            for index in [-(1i64 << 40), -3, -1, 0, 1, 7, 1 << 20] {
                let (a, b) = t.fill_both(band, index);
                let c = t.fill_portable(band, index);
                assert!(a.iter().flatten().any(|x| *x != 0.0));
                for (m, ((x, y), z)) in a.iter().zip(&b).zip(&c).enumerate() {
                    let (x, y, z) = (x.map(f64::to_bits), y.map(f64::to_bits), z.map(f64::to_bits));
                    assert_eq!(x, y, "{:?} band {band} tile {index} node {m}", p.kind);
                    assert_eq!(z, y, "{:?} band {band} tile {index} node {m}, lane by lane", p.kind);
                }
            }
        }
    }
    assert_eq!(parities.len(), 4, "every number of terms left over by the groups of four: {parities:?}");
}

/// Two instances of one track, the rear 0.5628 s (2.814 m) behind the front
/// as in full_vehicle_stack: they share their tiles, the rear reads the
/// tiles the front filled (about half the fills of two lone instances over
/// 3 s), and every sample is bit for bit a lone instance's. Without the
/// declared delay they still share and agree, and fill no more than two
/// lone ones (each keeps its own current tiles). A seed no other test uses,
/// so that only this test's instances share these tiles.
#[test]
fn a_delayed_reader_shares_the_front_tiles_and_their_values() {
    let (dt, steps, delay, speed) = (2.5e-4, 12_000, 0.5628, 5.0);
    for (seed, declared) in [(31_415, true), (27_182, false)] {
        let p = RoadParams { speed, seed, ..params(ProfileKind::Iso8608) };
        let (front, rear) = (Profile::new(&p).unwrap(), Profile::new(&p).unwrap());
        if declared {
            front.reach(0.0);
            rear.reach(delay);
        }
        let (lone_front, lone_rear) = (lone(&front), lone(&rear));
        assert!(table_of(&front).shares_with(table_of(&rear)));
        assert!(!table_of(&lone_front).shares_with(table_of(&front)));
        assert!(!table_of(&lone_front).shares_with(table_of(&lone_rear)));
        let before = table_of(&front).fills();
        let lone_before = table_of(&lone_front).fills() + table_of(&lone_rear).fills();
        for i in 0..steps {
            let t = i as f64 * dt;
            let tr = if t < delay { 0.0 } else { t - delay };
            assert_eq!(bits(&front.sample(t)), bits(&lone_front.sample(t)), "seed {seed}, front at {t} s");
            assert_eq!(bits(&rear.sample(tr)), bits(&lone_rear.sample(tr)), "seed {seed}, rear at {t} s");
        }
        let shared = table_of(&front).fills() - before;
        let alone = table_of(&lone_front).fills() + table_of(&lone_rear).fills() - lone_before;
        println!("seed {seed}, delay declared {declared}: {shared} tiles filled shared, {alone} by two lone instances");
        if declared {
            assert!((shared as f64) < 0.65 * alone as f64, "{shared} fills shared against {alone} lone");
        } else {
            assert!(shared <= alone, "{shared} fills shared against {alone} lone");
        }
    }
}

/// Shared tiles read from several threads at once (the parallel master),
/// each by its own instance and a clone of it (a saved FMU state), in
/// different orders with rollbacks, give the lone instance's samples bit
/// for bit.
#[test]
fn shared_tiles_read_from_threads_give_the_lone_values() {
    let p = RoadParams { seed: 16_180, ..params(ProfileKind::Iso8608) };
    let reference = lone(&Profile::new(&p).unwrap());
    let times: Vec<f64> = (0..4000).map(|i| i as f64 * 3.1e-4).collect();
    let expected: Vec<_> = times.iter().map(|&t| bits(&reference.sample(t))).collect();
    std::thread::scope(|scope| {
        for k in 0..4usize {
            let (p, times, expected) = (&p, &times, &expected);
            scope.spawn(move || {
                let a = Profile::new(p).unwrap();
                a.reach(0.1 * k as f64);
                let b = a.clone();
                for n in 0..times.len() {
                    // Thread k walks forwards, backwards or by strides.
                    let i = match k {
                        0 => n,
                        1 => times.len() - 1 - n,
                        _ => (n * (2 * k + 1)) % times.len(),
                    };
                    let j = i.saturating_sub(7);
                    assert_eq!(bits(&a.sample(times[i])), expected[i], "thread {k}, t = {}", times[i]);
                    assert_eq!(bits(&b.sample(times[j])), expected[j], "thread {k}, clone, t = {}", times[j]);
                }
            });
        }
    });
}
