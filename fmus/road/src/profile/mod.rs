//! Road and shaker excitation profiles of the `road` unit: pure mathematics, no FMI.
//!
//! A [`Profile`] is built once from [`RoadParams`] ([`Profile::new`] checks every
//! parameter it uses) and is immutable afterwards: [`Profile::sample`] is a pure
//! function of time, so FMU state get/set, rollback and repeated evaluation inside a
//! solver step all see the same signal. Every profile returns the displacement `y`
//! [m], its exact first and second time derivatives `y_dot` [m/s], `y_ddot` [m/s²],
//! and `distance` = `speed`·t [m].
//!
//! # Distance-based profiles (the vehicle moves at constant `speed` v)
//!
//! x = v·t; the profile is a function y(x); y_dot = y'(x)·v, y_ddot = y''(x)·v².
//!
//! * **flat**: y = 0.
//! * **bump** (Lafarge et al. 2018 §4.1, speed bump at 30 km/h): a haversine hump of
//!   height h and length L starting at x_b; with s = x − x_b,
//!   y = h/2·(1 − cos 2πs/L) = h·sin²(πs/L) for 0 ≤ s ≤ L, zero elsewhere.
//!   y and y_dot are continuous; y_ddot jumps by ±h/2·(2πv/L)² at both ends (a
//!   property of the haversine, not of the numerics). The sin² form is used so that
//!   the apex equals h exactly and small values near the ends keep their relative
//!   precision.
//! * **iso8608** (ISO 8608:2016; Chater et al. 2025 §5.2): a realisation of the
//!   displacement PSD Gd(n) = Gd(n0)·(n/n0)^−w, n0 = 0.1 cycle/m, waviness w = 2,
//!   Gd(n0) = 16·10⁻⁶·4^(k−1) m³ for class k = 1..8 (A..H, the geometric mean of each
//!   class), over [n_min, n_max]:
//!   y(x) = Σ_i A_i·cos(2π n_i x + φ_i) − Σ_i A_i·cos φ_i.
//!   The band is cut into N log-spaced bins, N = max(32, ⌈64·log2(n_max/n_min)⌉)
//!   (64 per octave); n_i is uniform inside bin i, φ_i uniform in [0, 2π), both
//!   from a ChaCha20 stream seeded with `seed`. A_i = sqrt(2·∫_bin Gd dn), the
//!   exact power of the bin (equal to the usual sqrt(2·Gd(n_i)·Δn_i) to first order),
//!   so the variance of y is exactly ∫ Gd over the band whatever the jitter. With 64
//!   lines per octave, the beam's half-power band at 91 Hz (2ζf ≈ 7 Hz, 0.85
//!   cycle/m at 30 km/h) holds about 7 lines. The jittered
//!   frequencies are incommensurate: the realisation has no period at all (a linear
//!   grid Δn would repeat every 1/Δn metres and needs (n_max − n_min)/Δn components:
//!   180 000 for a 10 km period up to 18 cycle/m). The constant −Σ A_i cos φ_i puts
//!   the road at y = 0 where the run starts (x = 0), so a quarter car that starts at
//!   its static equilibrium does not start with its tire pushed into the road; it
//!   only shifts the mean and is invisible in the PSD above n = 0.
//!   Cost: the direct sum ([`Profile::sample_direct`]) takes one sin/cos pair
//!   and six flops per component per sample, 684 components for the defaults
//!   (about 20–60 µs per sample here); [`Profile::sample`] interpolates tiles
//!   of that sum instead (`table.rs`: the components in bands of a factor 4 in
//!   wavenumber, each band's sum by quintic Hermite on 40 nodes per its
//!   shortest wavelength; band_random in one table of 32 nodes per period;
//!   y, y_dot, y_ddot within 1e-9, 1e-7, 1e-5 of their RMS of the direct
//!   sum): O(1) per sample, plus the filling of a 32-node
//!   tile of a band (one sin/cos and 32 rotations per component of the band)
//!   when a sample leaves that band's tiles. The finest band (the top two
//!   octaves) fills a tile every 43 mm of road for the defaults (every 52
//!   steps of 1e-4 s at 30 km/h); each band below it four times less often.
//!   The same holds for band_random (tiles in time).
//!
//! # Time-based profiles (lab shaker, seat floor)
//!
//! * **harmonic**: y_ddot = a·sin ωt, ω = 2πf; y_dot = −(a/ω)·cos ωt,
//!   y = −(a/ω²)·sin ωt (the zero-mean steady harmonic motion).
//! * **chirp**: linear sweep from f0 = `f_start` to f1 = `f_stop` over T =
//!   `sweep_time`, then held at f1: φ(t) = 2π(f0·t + k·t²/2), k = (f1 − f0)/T, for
//!   t ≤ T; φ(t) = φ(T) + 2π f1·(t − T) for t > T; y_ddot = a·sin φ(t) (f0 = 0 is
//!   allowed; down-sweeps too). The integrals are closed forms in the auxiliary
//!   Fresnel functions f(z), g(z) (Abramowitz & Stegun 7.3.5–7.3.6) of
//!   z = ν(t)·sqrt(2/|k|), with ν(t) = f0 + k·t the instantaneous frequency and
//!   σ = sign k:
//!   V(t) = −a/sqrt(2|k|)·[f(z)·cos φ + σ·g(z)·sin φ],
//!   Y(t) = σ·a/(2|k|)·[h(z)·cos φ − σ·z·g(z)·sin φ],  h(z) = 1/π − z·f(z),
//!   which satisfy V' = a·sin φ and Y' = V exactly; they are the "centred"
//!   integrals that tend to the local harmonic motion −a·cos φ/(2πν),
//!   −a·sin φ/(2πν)² as ν grows. Integration constants: from T on, the motion is
//!   exactly the zero-mean harmonic at f1 (y_dot = −a·cos φ/ω1, y = −a·sin φ/ω1²),
//!   so the displacement never drifts, however long the hold; before T,
//!   y_dot = V + ΔV, y = Y + ΔY + ΔV·(t − T), with ΔV, ΔY chosen to make y and y_dot
//!   continuous at T (|ΔV| ≤ a/ω1·|k|/(2π f1²): below 1e−7 m/s for the lab sweep).
//!   Consequence: y_dot(0) and y(0) are not zero. An acceleration sweep that
//!   starts at 0 Hz cannot start from rest without a velocity offset and a
//!   displacement drift ever after. Here, for f0 = 0, the shaker starts at
//!   y(0) = a/(2πk) with y_dot(0) = −a/(2·sqrt(2k)), up to ΔY and ΔV (16 mm and
//!   −0.11 m/s for 1 m/s², 0–200 Hz in 20 s); the acceleration, which is what a
//!   base-excited beam feels, is exactly a·sin φ from t = 0. For t < 0 (before any
//!   FMU run) the sweep formulas are continued analytically.
//!   The Fresnel functions come from a power series (z < 1.5), the continued
//!   fraction of the scaled complementary error function (1.5 ≤ z < 5.5) and the
//!   asymptotic series (z ≥ 5.5), to about 1e−15 absolute (the tests check them
//!   against Gauss–Legendre quadrature and against each other).
//! * **band_random** (Maciejewski et al., seat floor 0.5–12.5 Hz): flat
//!   acceleration PSD S = a_rms²/(f_hi − f_lo) in [f_lo, f_hi]:
//!   y_ddot = Σ_i A_i·sin(ω_i t + φ_i), y_dot = −Σ_i (A_i/ω_i)·cos(…),
//!   y = −Σ_i (A_i/ω_i²)·sin(…), all zero-mean; N = ⌈(f_hi − f_lo)/0.02 Hz⌉
//!   components clamped to [64, 2048] (600 for the default band: 0.02 Hz spacing, about 60 lines in
//!   the 1.2 Hz half-power band of the seated head mode), f_i uniform in
//!   its bin of width Δf, A_i = sqrt(2·S·Δf), so Σ A_i²/2 = a_rms² exactly; ChaCha20
//!   seeded with `seed`.
//! * **table**: (time, y) rows, interpolated by a cubic spline clamped to zero slope
//!   at both ends and held constant outside the table, so that y and y_dot are
//!   continuous everywhere (y_dot = 0 outside), y_dot is the exact derivative of y
//!   and y_ddot (piecewise linear inside, 0 outside) that of y_dot except at the
//!   two end rows, where it may jump by a finite amount.
//!
//! # Random numbers
//! `seed` (FMI Integer) → u64 by `seed as u32` → `ChaCha20Rng::seed_from_u64`; a
//! uniform number in [0, 1) is `(next_u64() >> 11)·2⁻⁵³`, so the realisation depends
//! only on the ChaCha20 stream, not on a distribution implementation. Per component,
//! in order of increasing frequency: first the jitter inside the bin, then the phase.
//!
//! # Assumptions
//! Point contact between tire and road (no enveloping by the contact patch; a
//! rectangular patch of length l would multiply each ISO component by
//! sin(πnl)/(πnl)); constant speed; the ISO n⁻² law is used beyond ISO's
//! classification band 0.011–2.83 cycle/m, up to `n_max`.
//!
//! # Defaults ([`RoadParams::default`]) and their sources
//! kind bump; speed 30 km/h (Lafarge §4.1, §4.3); bump 0.10 m high (Lafarge gives
//! no height: French speed-hump rule, décret 94-447 / NF P 98-300, 10 cm; UK Road
//! Humps Regulations 1999, 25–100 mm), 0.2 s·v = 1.667 m long (Lafarge §4.1–4.2:
//! up in 0–0.1 s, down in 0.1–0.2 s), starting at 0 m; ISO class C (assumption),
//! n 0.011–18 cycle/m (ISO's lowest classification frequency; 150 Hz at 30 km/h,
//! Chater's 0–150 Hz vehicle band); seed 1; harmonic 1 m/s² at 91 Hz (Lafarge §3);
//! chirp 0 → 200 Hz in 20 s at 1 m/s²; band_random 0.5–12.5 Hz (Maciejewski et
//! al.), 1 m/s² RMS (assumption: the paper gives no level).
//!
//! # Sources
//! ISO 8608:2016 (road classes, Gd(n0), waviness 2, n0 = 0.1 cycle/m); Lafarge et
//! al. 2018 (Mechatronics), §3 lab shaker, §4.1–4.2 speed bump at 30 km/h, §4.3
//! road tests at 10 and 30 km/h; Chater et al. 2025, ISO 8608 excitation (§5.2) and
//! the 0–150 Hz band; Maciejewski et al., seat platform random vibration
//! 0.5–12.5 Hz; Abramowitz & Stegun ch. 7 (Fresnel integrals and auxiliary
//! functions, 7.3.5–7.3.6, asymptotic series 7.3.27–7.3.28).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

mod chirp;
mod spline;
mod table;
#[cfg(test)]
mod tests;

use chirp::Chirp;
use spline::Spline;
use table::SineTable;

/// The profile kinds; the discriminants are the FMI enumeration values 1..7
/// (`kind as i32`, `kind as usize - 1` indexes a name table in this order).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ProfileKind {
    /// y = 0.
    Flat = 1,
    /// Haversine hump (Lafarge 2018 §4.1).
    Bump,
    /// ISO 8608 random road (Chater 2025, ISO 8608:2016).
    Iso8608,
    /// Harmonic base acceleration (lab shaker).
    Harmonic,
    /// Linear-sweep base acceleration (lab shaker).
    Chirp,
    /// Band-limited random base acceleration (seat floor).
    BandRandom,
    /// Tabulated (time, y), cubic spline.
    Table,
}

impl ProfileKind {
    /// All kinds in FMI enumeration order.
    pub const ALL: [ProfileKind; 7] = [
        ProfileKind::Flat,
        ProfileKind::Bump,
        ProfileKind::Iso8608,
        ProfileKind::Harmonic,
        ProfileKind::Chirp,
        ProfileKind::BandRandom,
        ProfileKind::Table,
    ];

    /// The FMI enumeration value, 1..=7.
    pub fn fmi_value(self) -> i32 {
        self as i32
    }

    /// The kind of an FMI enumeration value 1..=7, `None` otherwise.
    pub fn from_index(value: i32) -> Option<ProfileKind> {
        let i = usize::try_from(value).ok()?.checked_sub(1)?;
        ProfileKind::ALL.get(i).copied()
    }

    /// As [`ProfileKind::from_index`], with an error naming the parameter.
    pub fn from_fmi(value: i32) -> Result<ProfileKind, ProfileError> {
        ProfileKind::from_index(value).ok_or(ProfileError::UnknownKind { value })
    }

    /// The enumeration item name, as in the model description and docs/interfaces.md.
    pub const fn name(self) -> &'static str {
        match self {
            ProfileKind::Flat => "flat",
            ProfileKind::Bump => "bump",
            ProfileKind::Iso8608 => "iso8608",
            ProfileKind::Harmonic => "harmonic",
            ProfileKind::Chirp => "chirp",
            ProfileKind::BandRandom => "band_random",
            ProfileKind::Table => "table",
        }
    }
}

/// Why a profile cannot be built: the parameter, its value and unit, and the
/// bound it breaks (for the table, the row).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProfileError {
    #[error("{name} = {value} {unit} must be finite")]
    NotFinite { name: &'static str, value: f64, unit: &'static str },
    #[error("{name} = {value} {unit} must be > 0")]
    NotPositive { name: &'static str, value: f64, unit: &'static str },
    #[error("{name} = {value} {unit} must be >= 0")]
    Negative { name: &'static str, value: f64, unit: &'static str },
    #[error("profile = {value} must be 1..7 (flat, bump, iso8608, harmonic, chirp, band_random, table)")]
    UnknownKind { value: i32 },
    #[error("iso_class = {class} must be 1..8 (A..H)")]
    IsoClass { class: i32 },
    /// A band's lower edge not below its upper one (`unit` both's).
    #[error("{low_name} = {low} {unit} must be < {high_name} = {high} {unit}")]
    EmptyBand { low_name: &'static str, low: f64, high_name: &'static str, high: f64, unit: &'static str },
    #[error(
        "n_max/n_min = {n_max}/{n_min} spans {octaves:.1} octaves; at most {ISO_MAX_OCTAVES} \
         ({} components of 64 per octave)",
        ISO_MAX_OCTAVES * ISO_BINS_PER_OCTAVE
    )]
    TooManyOctaves { n_min: f64, n_max: f64, octaves: f64 },
    #[error("table has {rows} rows; it needs at least 2 (time, y)")]
    TooFewRows { rows: usize },
    /// `row` counts from 1.
    #[error("table row {row} (time = {t} s, y = {y} m) is not finite")]
    RowNotFinite { row: usize, t: f64, y: f64 },
    #[error("table row {row} time = {t} s must be > the previous row's {previous} s (strictly increasing)")]
    NotIncreasing { row: usize, t: f64, previous: f64 },
}

/// Parameters of the road unit (all SI). Only the ones the selected `kind` uses are
/// checked and used; `speed` is always used (for `distance`).
#[derive(Clone, Debug, PartialEq)]
pub struct RoadParams {
    /// Profile kind.
    pub kind: ProfileKind,
    /// Vehicle speed [m/s], ≥ 0.
    pub speed: f64,
    /// Bump height [m] (negative: a haversine dip).
    pub bump_height: f64,
    /// Bump length along the road [m], > 0.
    pub bump_length: f64,
    /// Distance from the start to the foot of the bump [m], ≥ 0.
    pub bump_distance: f64,
    /// ISO 8608 class 1..=8 (A..H).
    pub iso_class: i32,
    /// Lowest spatial frequency [cycle/m], > 0.
    pub n_min: f64,
    /// Highest spatial frequency [cycle/m], > n_min.
    pub n_max: f64,
    /// Length of the tire's contact patch [m], ≥ 0 (0: a point contact).
    pub contact_length: f64,
    /// Seed of the random profiles (iso8608, band_random).
    pub seed: i32,
    /// Base acceleration amplitude of harmonic and chirp [m/s²], ≥ 0.
    pub amplitude: f64,
    /// Harmonic frequency [Hz], > 0.
    pub frequency: f64,
    /// Chirp start frequency [Hz], ≥ 0.
    pub f_start: f64,
    /// Chirp stop frequency [Hz], > 0 (held after the sweep).
    pub f_stop: f64,
    /// Chirp sweep duration [s], > 0.
    pub sweep_time: f64,
    /// Lower edge of the band_random band [Hz], > 0.
    pub band_f_low: f64,
    /// Upper edge of the band_random band [Hz], > band_f_low.
    pub band_f_high: f64,
    /// RMS of the band_random acceleration [m/s²], ≥ 0.
    pub band_rms: f64,
    /// Table rows (time [s], y [m]), strictly increasing time; loaded by the adapter.
    pub table: Vec<(f64, f64)>,
}

/// 30 km/h in m/s (Lafarge §4.1 and §4.3).
pub const DEFAULT_SPEED: f64 = 30.0 / 3.6;

impl Default for RoadParams {
    fn default() -> Self {
        RoadParams {
            // The speed-bump case of Lafarge §4.1, the papers' reference road event.
            kind: ProfileKind::Bump,
            // 30 km/h: Lafarge §4.1 (bump) and §4.3 (road tests at 10 and 30 km/h).
            speed: DEFAULT_SPEED,
            // Lafarge gives no height. 0.10 m: the French regulatory height of a
            // speed hump (décret 94-447, NF P 98-300: 10 cm ± 1 cm) and the UK upper
            // limit (Highways (Road Humps) Regulations 1999: 25–100 mm).
            bump_height: 0.10,
            // Lafarge §4.1–4.2: up in 0–0.1 s, down in 0.1–0.2 s at 30 km/h: 0.2 s·v.
            bump_length: 0.2 * DEFAULT_SPEED,
            // The bump starts at t = 0, as on Lafarge's time axis (Figs. 20–21).
            bump_distance: 0.0,
            // Class C (3), the "average road" middle class (assumption: the papers
            // name no class).
            iso_class: 3,
            // ISO 8608's lowest classification frequency.
            n_min: 0.011,
            // 18 cycle/m = 150 Hz at 30 km/h: Chater §2's 0–150 Hz band of vehicle
            // vibration, covering the beam's 91–103 Hz first mode with margin.
            n_max: 18.0,
            // A point contact: the profile as ISO 8608 specifies it. A tire
            // envelops wavelengths shorter than its contact patch (0.1-0.2 m
            // for a passenger car); the road scenarios set it.
            contact_length: 0.0,
            seed: 1,
            // Lafarge §3: 1 m/s² base acceleration (beam without tip mass).
            amplitude: 1.0,
            // Lafarge §3: measured first mode of the beam without tip mass.
            frequency: 91.0,
            // The lab sweep 0–200 Hz; 20 s gives 10 Hz/s, well below the
            // quasi-stationary limit (2ζf)² ≈ 50 Hz/s of the beam's modes.
            f_start: 0.0,
            f_stop: 200.0,
            sweep_time: 20.0,
            // Maciejewski: random platform vibration 0.5–12.5 Hz.
            band_f_low: 0.5,
            band_f_high: 12.5,
            // Assumption: the paper gives no level; 1 m/s² RMS.
            band_rms: 1.0,
            table: Vec::new(),
        }
    }
}

/// One evaluation of the profile.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Sample {
    /// Displacement [m].
    pub y: f64,
    /// Velocity [m/s].
    pub y_dot: f64,
    /// Acceleration [m/s²].
    pub y_ddot: f64,
    /// Distance travelled, speed·t [m].
    pub distance: f64,
}

/// ISO 8608 Gd(n0) [m³] of class 1..=8 (A..H): 16·10⁻⁶·4^(k−1), the geometric mean
/// of the class. NaN for a class outside 1..=8.
pub fn iso8608_gd0(class: i32) -> f64 {
    if (1..=8).contains(&class) {
        16e-6 * 4f64.powi(class - 1)
    } else {
        f64::NAN
    }
}

/// ISO 8608 displacement PSD Gd(n) = Gd(n0)·(n/n0)⁻² [m³], n0 = 0.1 cycle/m, n in
/// cycle/m. NaN for a class outside 1..=8 or n ≤ 0.
pub fn iso8608_psd(class: i32, n: f64) -> f64 {
    if n > 0.0 {
        iso8608_gd0(class) * (ISO_N0 / n).powi(2)
    } else {
        f64::NAN
    }
}

/// ISO 8608 reference spatial frequency [cycle/m].
pub const ISO_N0: f64 = 0.1;

/// Components per octave of the ISO realisation.
const ISO_BINS_PER_OCTAVE: f64 = 64.0;
/// Widest ISO band accepted (0.011 to 720 cycle/m); bounds the cost of `sample`.
const ISO_MAX_OCTAVES: f64 = 16.0;
/// Nominal line spacing of band_random [Hz].
const BAND_DF: f64 = 0.02;

/// One sinusoidal component: amplitude, angular frequency (rad/m or rad/s), phase,
/// and the amplitudes of its first and second derivative (iso8608: A·k, A·k²) or
/// integral (band_random: A/ω, A/ω²), precomputed to keep divisions out of `sample`.
#[derive(Clone, Debug, PartialEq)]
struct Component {
    amp: f64,
    k: f64,
    phase: f64,
    a1: f64,
    a2: f64,
}

#[derive(Clone, Debug, PartialEq)]
enum Shape {
    Flat,
    Bump { h: f64, len: f64, start: f64 },
    Iso { comps: Vec<Component>, offset: f64, band: (f64, f64), table: SineTable },
    Harmonic { amp: f64, w: f64 },
    Chirp(Chirp),
    BandRandom { comps: Vec<Component>, table: SineTable },
    Table(Spline),
}

/// A road profile: built once, immutable, `Clone + Send + Sync`.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    kind: ProfileKind,
    speed: f64,
    shape: Shape,
}

fn finite(name: &'static str, value: f64, unit: &'static str) -> Result<f64, ProfileError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ProfileError::NotFinite { name, value, unit })
    }
}

fn positive(name: &'static str, value: f64, unit: &'static str) -> Result<f64, ProfileError> {
    finite(name, value, unit)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(ProfileError::NotPositive { name, value, unit })
    }
}

fn non_negative(name: &'static str, value: f64, unit: &'static str) -> Result<f64, ProfileError> {
    finite(name, value, unit)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(ProfileError::Negative { name, value, unit })
    }
}

/// Uniform in [0, 1) from the raw 64-bit stream (53 random bits).
fn uniform(rng: &mut ChaCha20Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn rng_for(seed: i32) -> ChaCha20Rng {
    ChaCha20Rng::seed_from_u64(u64::from(seed as u32))
}

impl Profile {
    /// Builds the profile; `Err` names the offending parameter and what is wrong.
    pub fn new(p: &RoadParams) -> Result<Profile, ProfileError> {
        let speed = non_negative("speed", p.speed, "m/s")?;
        let shape = match p.kind {
            ProfileKind::Flat => Shape::Flat,
            ProfileKind::Bump => {
                let h = finite("bump_height", p.bump_height, "m")?;
                let len = positive("bump_length", p.bump_length, "m")?;
                let start = non_negative("bump_distance", p.bump_distance, "m")?;
                Shape::Bump { h, len, start }
            }
            ProfileKind::Iso8608 => Self::build_iso(p)?,
            ProfileKind::Harmonic => {
                let amp = non_negative("amplitude", p.amplitude, "m/s2")?;
                let f = positive("frequency", p.frequency, "Hz")?;
                Shape::Harmonic { amp, w: TAU * f }
            }
            ProfileKind::Chirp => Self::build_chirp(p)?,
            ProfileKind::BandRandom => Self::build_band(p)?,
            ProfileKind::Table => Shape::Table(Spline::new(&p.table)?),
        };
        Ok(Profile { kind: p.kind, speed, shape })
    }

    fn build_iso(p: &RoadParams) -> Result<Shape, ProfileError> {
        if !(1..=8).contains(&p.iso_class) {
            return Err(ProfileError::IsoClass { class: p.iso_class });
        }
        let n_min = positive("n_min", p.n_min, "cycle/m")?;
        let n_max = positive("n_max", p.n_max, "cycle/m")?;
        if n_min >= n_max {
            let (low_name, high_name, unit) = ("n_min", "n_max", "cycle/m");
            return Err(ProfileError::EmptyBand { low_name, low: n_min, high_name, high: n_max, unit });
        }
        let octaves = (n_max / n_min).log2();
        if octaves > ISO_MAX_OCTAVES {
            return Err(ProfileError::TooManyOctaves { n_min, n_max, octaves });
        }
        let n = ((ISO_BINS_PER_OCTAVE * octaves).ceil() as usize).max(32);
        let ratio = (n_max / n_min).powf(1.0 / n as f64);
        // Gd(n) = c·n⁻², so ∫_a^b Gd dn = c·(1/a − 1/b).
        let c = iso8608_gd0(p.iso_class) * ISO_N0 * ISO_N0;
        let patch = non_negative("contact_length", p.contact_length, "m")?;
        let mut rng = rng_for(p.seed);
        let mut comps = Vec::with_capacity(n);
        for i in 0..n {
            let lo = n_min * ratio.powi(i as i32);
            let hi = if i + 1 == n { n_max } else { n_min * ratio.powi(i as i32 + 1) };
            let ni = lo + uniform(&mut rng) * (hi - lo);
            let phase = TAU * uniform(&mut rng);
            let k = TAU * ni;
            // The profile averaged over the contact patch: a cosine of
            // wavenumber k keeps sin(k L/2) / (k L/2) of its amplitude.
            let half = 0.5 * k * patch;
            let envelope = if half > 0.0 { half.sin() / half } else { 1.0 };
            let amp = (2.0 * c * (1.0 / lo - 1.0 / hi)).sqrt() * envelope;
            comps.push(Component { amp, k, phase, a1: amp * k, a2: amp * k * k });
        }
        let table = SineTable::new(comps.iter().map(|c| (c.amp, c.k, c.phase)));
        // Σ A_i cos φ_i as the table adds it (by band), so that the tiled
        // profile is exactly 0 at x = 0; summed in the components' order it
        // differs by a rounding (1e-18 m for the defaults).
        let offset = table.eval(0.0)[0];
        Ok(Shape::Iso { comps, offset, band: (n_min, n_max), table })
    }

    fn build_band(p: &RoadParams) -> Result<Shape, ProfileError> {
        let f_lo = positive("band_f_low", p.band_f_low, "Hz")?;
        let f_hi = positive("band_f_high", p.band_f_high, "Hz")?;
        if f_lo >= f_hi {
            let (low_name, high_name, unit) = ("band_f_low", "band_f_high", "Hz");
            return Err(ProfileError::EmptyBand { low_name, low: f_lo, high_name, high: f_hi, unit });
        }
        let rms = non_negative("band_rms", p.band_rms, "m/s2")?;
        let n = (((f_hi - f_lo) / BAND_DF).ceil() as usize).clamp(64, 2048);
        let df = (f_hi - f_lo) / n as f64;
        let amp = rms * (2.0 / n as f64).sqrt();
        let mut rng = rng_for(p.seed);
        let comps: Vec<Component> = (0..n)
            .map(|i| {
                let f = f_lo + (i as f64 + uniform(&mut rng)) * df;
                let phase = TAU * uniform(&mut rng);
                let w = TAU * f;
                Component { amp, k: w, phase, a1: amp / w, a2: amp / (w * w) }
            })
            .collect();
        // y = −Σ a2·sin θ = Σ a2·cos(θ + π/2).
        let table = SineTable::new(comps.iter().map(|c| (c.a2, c.k, c.phase + FRAC_PI_2)));
        Ok(Shape::BandRandom { comps, table })
    }

    fn build_chirp(p: &RoadParams) -> Result<Shape, ProfileError> {
        let amp = non_negative("amplitude", p.amplitude, "m/s2")?;
        let f0 = non_negative("f_start", p.f_start, "Hz")?;
        let f1 = positive("f_stop", p.f_stop, "Hz")?;
        let t_end = positive("sweep_time", p.sweep_time, "s")?;
        let k = (f1 - f0) / t_end;
        let w1 = TAU * f1;
        let mut c = Chirp { amp, f0, k, t_end, w1, phi_end: 0.0, dv: 0.0, dy: 0.0 };
        c.phi_end = c.phase(t_end);
        if k != 0.0 {
            let (v, y) = c.centred(t_end);
            let (s, co) = c.phi_end.sin_cos();
            c.dv = -amp * co / w1 - v;
            c.dy = -amp * s / (w1 * w1) - y;
        }
        Ok(Shape::Chirp(c))
    }

    /// The profile kind.
    pub fn kind(&self) -> ProfileKind {
        self.kind
    }

    /// The speed [m/s].
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Number of sinusoidal components (iso8608, band_random), else 0.
    pub fn n_components(&self) -> usize {
        match &self.shape {
            Shape::Iso { comps, .. } | Shape::BandRandom { comps, .. } => comps.len(),
            _ => 0,
        }
    }

    /// One line for the logger: kind, sizes, band in time frequency.
    pub fn summary(&self) -> String {
        let v = self.speed;
        match &self.shape {
            Shape::Flat => "flat road".to_string(),
            Shape::Bump { h, len, start } => format!(
                "bump: haversine {h} m high, {len} m long from {start} m; at {v} m/s crossed in {} s, peak |y_ddot| {} m/s2",
                if v > 0.0 { len / v } else { f64::INFINITY },
                h.abs() / 2.0 * (TAU * v / len).powi(2)
            ),
            Shape::Iso { comps, band: (n_lo, n_hi), .. } => {
                format!(
                    "iso8608: {} components, {n_lo:.4}..{n_hi:.3} cycle/m = {:.3}..{:.1} Hz at {v} m/s",
                    comps.len(),
                    n_lo * v,
                    n_hi * v
                )
            }
            Shape::Harmonic { amp, w } => format!(
                "harmonic: {amp} m/s2 at {} Hz, displacement amplitude {} m",
                w / TAU,
                amp / (w * w)
            ),
            Shape::Chirp(c) => format!(
                "chirp: {amp} m/s2, {} -> {} Hz in {} s, then held; y(0) = {} m, y_dot(0) = {} m/s",
                c.f0,
                c.w1 / TAU,
                c.t_end,
                self.sample(0.0).y,
                self.sample(0.0).y_dot,
                amp = c.amp
            ),
            Shape::BandRandom { comps, .. } => {
                let rms2: f64 = comps.iter().map(|c| c.amp * c.amp / 2.0).sum();
                format!("band_random: {} components, acceleration RMS {} m/s2", comps.len(), rms2.sqrt())
            }
            Shape::Table(s) => format!(
                "table: {} rows, {} .. {} s, clamped cubic spline",
                s.t.len(),
                s.t[0],
                s.t[s.t.len() - 1]
            ),
        }
    }

    /// Evaluates the profile at time `t` [s]. Pure: the same t gives the same
    /// sample whatever was evaluated before (the sums of sinusoids are
    /// interpolated from tiles that depend on t only: see `table.rs`).
    pub fn sample(&self, t: f64) -> Sample {
        let v = self.speed;
        match &self.shape {
            Shape::Iso { offset, table, .. } => {
                let x = v * t;
                let [f, d1, d2] = table.eval(x);
                Sample { y: f - offset, y_dot: d1 * v, y_ddot: d2 * v * v, distance: x }
            }
            Shape::BandRandom { table, .. } => {
                let [y, y_dot, y_ddot] = table.eval(t);
                Sample { y, y_dot, y_ddot, distance: v * t }
            }
            _ => self.sample_direct(t),
        }
    }

    /// Declares that this profile will be sampled `delay` [s] late (a rear
    /// wheel: `delay` = wheelbase / speed). Identical tabulated sums (iso8608,
    /// band_random: the same parameters and seed) share their tiles within
    /// the process, and the tiles are kept for the readers' spread of
    /// delays: the front wheel's tiles are still there when the rear one
    /// comes by (`table.rs`). Only the memory kept depends on it, never a
    /// value. Allocates: call it when the profile is set up.
    pub fn reach(&self, delay: f64) {
        match &self.shape {
            Shape::Iso { table, .. } => table.reach(delay * self.speed),
            Shape::BandRandom { table, .. } => table.reach(delay),
            _ => {}
        }
    }

    /// The node spacing of the tabulated sums (iso8608: m, band_random: s).
    pub fn table_spacing(&self) -> Option<f64> {
        match &self.shape {
            Shape::Iso { table, .. } | Shape::BandRandom { table, .. } => Some(table.spacing()),
            _ => None,
        }
    }

    /// The profile by its defining formulas: for iso8608 and band_random the
    /// direct sum of the sinusoids (one sin/cos pair per component), which
    /// [`Profile::sample`] interpolates.
    pub fn sample_direct(&self, t: f64) -> Sample {
        let v = self.speed;
        let x = v * t;
        let (y, y_dot, y_ddot) = match &self.shape {
            Shape::Flat => (0.0, 0.0, 0.0),
            Shape::Bump { h, len, start } => {
                let s = x - start;
                if (0.0..=*len).contains(&s) {
                    let u = s / len;
                    let sn = (PI * u).sin();
                    let (s2, c2) = (TAU * u).sin_cos();
                    let g = PI / len;
                    (h * sn * sn, h * g * s2 * v, 2.0 * h * g * g * c2 * v * v)
                } else {
                    (0.0, 0.0, 0.0)
                }
            }
            Shape::Iso { comps, offset, .. } => {
                let (mut y, mut d1, mut d2) = (0.0, 0.0, 0.0);
                for c in comps {
                    let (s, co) = (c.k * x + c.phase).sin_cos();
                    y += c.amp * co;
                    d1 -= c.a1 * s;
                    d2 -= c.a2 * co;
                }
                (y - offset, d1 * v, d2 * v * v)
            }
            Shape::Harmonic { amp, w } => {
                let (s, c) = (w * t).sin_cos();
                (-amp / (w * w) * s, -amp / w * c, amp * s)
            }
            Shape::Chirp(c) => c.eval(t),
            Shape::BandRandom { comps, .. } => {
                let (mut y, mut d1, mut d2) = (0.0, 0.0, 0.0);
                for c in comps {
                    let (s, co) = (c.k * t + c.phase).sin_cos();
                    d2 += c.amp * s;
                    d1 -= c.a1 * co;
                    y -= c.a2 * s;
                }
                (y, d1, d2)
            }
            Shape::Table(s) => s.eval(t),
        };
        Sample { y, y_dot, y_ddot, distance: x }
    }
}
