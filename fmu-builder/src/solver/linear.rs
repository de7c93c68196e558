//! The exact step of a linear unit, for [`crate::Model::linear`].
//!
//! A unit is linear at its parameters when every state's rate is affine in
//! the states and the Real inputs, except for integrals: states whose rate is
//! quadratic in them and which no rate reads (the energy ledger). Over a step
//! the master holds each input on a line, `u(t) = u0 + u1 (t - t0)`; a Real
//! the unit computes at the communication point and keeps over the step (a
//! held value, `Declarations::held`: piezo_stack's current) is a constant `c`
//! there. So the augmented vector `X = (x, u, u1, c, 1)` obeys `X' = F X`
//! with a constant `F`, and
//!
//! - the states at the end of the step are `e^{F h} X0`;
//! - an integral's increment is `X0ᵀ G X0`, where `G = ∫_0^h e^{Fᵀτ} S e^{Fτ} dτ`
//!   and `S` is its rate as a quadratic form in `X`.
//!
//! So a step is a few small matrix-vector products, with no truncation error
//! and no step control. `F` and every `S` are read off the model's own
//! `derivatives` by probing (unit vectors and their pairwise sums), and the
//! claim is checked on points the probes did not use: at three scales, at a
//! second time, with the event indicators constant. A model that fails the
//! check keeps its integrator (the instance logs why).
//!
//! Per step size `h` the matrices are computed once (a [`Propagator`]):
//! `e^{F h0}` and `G(h0)` for `h0 = h / 2^s` with `|F h0| <= 1/2`, by
//! nalgebra's Padé matrix exponential and Van Loan's block exponential
//! (C. F. Van Loan, "Computing integrals involving the matrix exponential",
//! IEEE TAC 23(3), 1978), then doubled `s` times with
//! `G(2h) = G(h) + e^{Fᵀh} G(h) e^{Fh}`, which keeps the decaying modes of a
//! long step from cancelling. States that neither change nor are read (an
//! unused mode, a load switched off) and inputs no rate reads are left out
//! of `X`.

use nalgebra::DMatrix;
use std::sync::Arc;

/// Relative size below which a probed coefficient is rounding: zero.
const ROUNDING: f64 = 64.0 * f64::EPSILON;
/// How closely the probed forms must reproduce the rates at the check points,
/// relative to the sum of the magnitudes of their terms.
const CHECK: f64 = 1e-9;
/// Step sizes whose matrices one instance keeps; a master that changes its
/// step more often than this gets the integrator for the other steps.
const MAX_STEP_SIZES: usize = 4;

/// The model's rates and event indicators as functions of the states and of
/// `u`: the Real inputs (in the framework's input order), then the held
/// values (in their declaration order), at a fixed time.
pub trait Probe {
    fn rates(&mut self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]);
    fn indicators(&mut self, t: f64, x: &[f64], u: &[f64], z: &mut [f64]);
}

/// Why a model declared linear is not, for its log message.
#[derive(Debug, Clone, PartialEq)]
pub enum NotLinear {
    IntegralRead { state: usize },
    Rate { state: usize, rate: f64, form: f64 },
    Indicator { indicator: usize },
    NotFinite { state: usize },
}

impl NotLinear {
    /// The reason, the state called by `name(index)`.
    pub fn describe(&self, name: impl Fn(usize) -> String) -> String {
        match *self {
            NotLinear::IntegralRead { state } => format!(
                "the rate of {} is quadratic in the states and inputs, and a rate reads it (only an integral that no rate reads may be quadratic)",
                name(state)
            ),
            NotLinear::Rate { state, rate, form } => format!(
                "the rate of {} is not affine or quadratic in the states and inputs, or changes with time: {rate} at a check point, {form} from the probes",
                name(state)
            ),
            NotLinear::Indicator { indicator } => format!("event indicator {indicator} changes with the states or inputs"),
            NotLinear::NotFinite { state } => format!(
                "the rate of {} is not finite at a probe (does it read a variable that is not a state, an input or a parameter?)",
                name(state)
            ),
        }
    }
}

impl std::fmt::Display for NotLinear {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe(|state| format!("state {state}")))
    }
}

impl std::error::Error for NotLinear {}

/// A rate as a quadratic form in the primal coordinates `w = (x, u, c)`:
/// `c + b·w + wᵀ q w`, `q` symmetric and dense (p x p, row-major).
#[derive(Debug, Clone)]
struct Form {
    c: f64,
    b: Vec<f64>,
    q: Vec<f64>,
}

impl Form {
    fn value(&self, w: &[f64]) -> (f64, f64) {
        let p = w.len();
        let (mut value, mut size) = (self.c, self.c.abs());
        for i in 0..p {
            let lin = self.b[i] * w[i];
            value += lin;
            size += lin.abs();
            for j in 0..p {
                let quad = self.q[i * p + j] * w[i] * w[j];
                value += quad;
                size += quad.abs();
            }
        }
        (value, size)
    }

    fn is_affine(&self) -> bool {
        self.q.iter().all(|&q| q == 0.0)
    }

    fn is_zero(&self) -> bool {
        self.c == 0.0 && self.is_affine() && self.b.iter().all(|&b| b == 0.0)
    }

    /// Whether the rate reads primal coordinate `i`.
    fn reads(&self, i: usize) -> bool {
        let p = self.b.len();
        self.b[i] != 0.0 || (0..p).any(|j| self.q[i * p + j] != 0.0)
    }
}

/// A linear unit's structure: which states move, which are integrals, and
/// the generator `F` and the forms `S` over
/// `X = (x[motion], u[inputs], u1[inputs], c[held], 1)`.
#[derive(Debug)]
pub struct LinearSystem {
    /// States propagated by `e^{F h}`, in the order of `X`.
    motion: Vec<usize>,
    /// Integral states, one form each.
    integrals: Vec<usize>,
    /// Input slots read by some rate, in the order of `X`.
    inputs: Vec<usize>,
    /// Held values read by some rate (their index among the held values), in
    /// the order of `X`: constant over a step, so without a slope coordinate.
    held: Vec<usize>,
    generator: DMatrix<f64>,
    forms: Vec<DMatrix<f64>>,
}

impl LinearSystem {
    /// Reads the generator and the forms off `probe` at time `t` for `n`
    /// states, `m` inputs, `k` held values and `n_z` event indicators, and
    /// checks them.
    pub fn probe(
        probe: &mut dyn Probe,
        t: f64,
        n: usize,
        m: usize,
        k: usize,
        n_z: usize,
    ) -> Result<LinearSystem, NotLinear> {
        let p = n + m + k;
        let mut w = vec![0.0; p];
        let mut at = |w: &[f64]| -> Result<Vec<f64>, NotLinear> {
            let mut dx = vec![0.0; n];
            probe.rates(t, &w[..n], &w[n..], &mut dx);
            match dx.iter().position(|r| !r.is_finite()) {
                Some(state) => Err(NotLinear::NotFinite { state }),
                None => Ok(dx),
            }
        };
        let r0 = at(&w)?;
        let mut plus = Vec::with_capacity(p);
        let mut minus = Vec::with_capacity(p);
        for i in 0..p {
            w[i] = 1.0;
            plus.push(at(&w)?);
            w[i] = -1.0;
            minus.push(at(&w)?);
            w[i] = 0.0;
        }
        let mut forms: Vec<Form> = (0..n).map(|k| Form { c: r0[k], b: vec![0.0; p], q: vec![0.0; p * p] }).collect();
        for i in 0..p {
            for (k, f) in forms.iter_mut().enumerate() {
                f.b[i] = 0.5 * (plus[i][k] - minus[i][k]);
                f.q[i * p + i] = 0.5 * (plus[i][k] + minus[i][k]) - r0[k];
            }
        }
        for i in 0..p {
            for j in i + 1..p {
                w[i] = 1.0;
                w[j] = 1.0;
                let both = at(&w)?;
                w[i] = 0.0;
                w[j] = 0.0;
                for (k, f) in forms.iter_mut().enumerate() {
                    let cross = both[k] - r0[k] - f.b[i] - f.b[j] - f.q[i * p + i] - f.q[j * p + j];
                    f.q[i * p + j] = 0.5 * cross;
                    f.q[j * p + i] = 0.5 * cross;
                }
            }
        }
        for f in &mut forms {
            let scale = f.b.iter().chain(&f.q).fold(f.c.abs(), |s, &v| s.max(v.abs()));
            let zero_small = |v: &mut f64| {
                if v.abs() <= ROUNDING * scale {
                    *v = 0.0
                }
            };
            zero_small(&mut f.c);
            f.b.iter_mut().for_each(zero_small);
            f.q.iter_mut().for_each(zero_small);
        }
        check(probe, &forms, t, n, m + k, n_z)?;

        let integrals: Vec<usize> = (0..n).filter(|&k| !forms[k].is_affine()).collect();
        if let Some(&state) = integrals.iter().find(|&&s| forms.iter().any(|f| f.reads(s))) {
            return Err(NotLinear::IntegralRead { state });
        }
        let read = |i: usize| forms.iter().any(|f| f.reads(i));
        let motion: Vec<usize> = (0..n).filter(|&k| forms[k].is_affine() && (!forms[k].is_zero() || read(k))).collect();
        let inputs: Vec<usize> = (0..m).filter(|&j| read(n + j)).collect();
        let held: Vec<usize> = (0..k).filter(|&c| read(n + m + c)).collect();

        // Positions in X of the primal coordinates kept, and of the rest.
        let (nm, mk, kh) = (motion.len(), inputs.len(), held.len());
        let size = nm + 2 * mk + kh + 1;
        let one = size - 1;
        let mut position = vec![None; p];
        for (a, &s) in motion.iter().enumerate() {
            position[s] = Some(a);
        }
        for (b, &j) in inputs.iter().enumerate() {
            position[n + j] = Some(nm + b);
        }
        for (e, &c) in held.iter().enumerate() {
            position[n + m + c] = Some(nm + 2 * mk + e);
        }
        let mut generator = DMatrix::zeros(size, size);
        for (a, &s) in motion.iter().enumerate() {
            let f = &forms[s];
            generator[(a, one)] = f.c;
            for (i, pos) in position.iter().enumerate() {
                if let Some(c) = pos {
                    generator[(a, *c)] = f.b[i];
                }
            }
        }
        for b in 0..mk {
            generator[(nm + b, nm + mk + b)] = 1.0;
        }
        let forms = integrals
            .iter()
            .map(|&s| {
                let f = &forms[s];
                let mut s = DMatrix::zeros(size, size);
                s[(one, one)] = f.c;
                for (i, pi) in position.iter().enumerate() {
                    let Some(a) = *pi else { continue };
                    s[(a, one)] = 0.5 * f.b[i];
                    s[(one, a)] = 0.5 * f.b[i];
                    for (j, pj) in position.iter().enumerate() {
                        if let Some(c) = *pj {
                            s[(a, c)] = f.q[i * p + j];
                        }
                    }
                }
                s
            })
            .collect();
        Ok(LinearSystem { motion, integrals, inputs, held, generator, forms })
    }

    /// The matrices of a step of `h` seconds.
    pub fn propagator(&self, h: f64) -> Propagator {
        let size = self.generator.nrows();
        // Scaled coordinates Y = X / d, by powers of two (exact): an input's
        // coupling (a current into a small capacitance: 1/c_p = 2e7) is not a
        // rate of the dynamics, and left in F it would set the number of
        // squarings, whose rounding piles up.
        let d = self.scales(h);
        let f = DMatrix::from_fn(size, size, |i, j| self.generator[(i, j)] * d[j] / d[i]);
        let norm = (0..size).map(|i| f.row(i).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max) * h;
        let doublings = if norm > 0.5 { (norm / 0.5).log2().ceil().min(200.0) as i32 } else { 0 };
        let h0 = h / 2f64.powi(doublings);
        let mut phi = (&f * h0).exp();
        let mut grams: Vec<DMatrix<f64>> = self
            .forms
            .iter()
            .map(|s| {
                let s = DMatrix::from_fn(size, size, |i, j| s[(i, j)] * d[i] * d[j]);
                // Van Loan: exp([[-Fᵀ, S], [0, F]] h0) has e^{F h0} below on
                // the right and e^{-Fᵀ h0} G(h0) above. The form is scaled to
                // a unit entry first (the block is linear in it).
                let sigma = s.amax();
                if sigma == 0.0 {
                    return DMatrix::zeros(size, size);
                }
                let mut c = DMatrix::zeros(2 * size, 2 * size);
                c.view_mut((0, 0), (size, size)).copy_from(&(-f.transpose() * h0));
                c.view_mut((0, size), (size, size)).copy_from(&(s * (h0 / sigma)));
                c.view_mut((size, size), (size, size)).copy_from(&(&f * h0));
                let e = c.exp();
                let upper = e.view((0, size), (size, size));
                phi.transpose() * upper * sigma
            })
            .collect();
        for _ in 0..doublings {
            for g in &mut grams {
                *g = &*g + phi.transpose() * &*g * &phi;
            }
            phi = &phi * &phi;
        }
        // Back to X: e^{F h} = D e^{F_Y h} D⁻¹, G = D⁻¹ G_Y D⁻¹.
        // Only the entries that are not exactly zero are kept: a state's row
        // reads few coordinates (a charge its current, a force integral its
        // force and slope), and an integral few products (v_p i_p: v_p i_p and
        // v_p' i_p), where the dense forms cost size and size (size + 1) / 2.
        let nm = self.motion.len();
        let (mut phi_entries, mut phi_ends) = (Vec::new(), Vec::with_capacity(nm));
        for a in 0..nm {
            for c in 0..size {
                let v = phi[(a, c)] * d[a] / d[c];
                if v != 0.0 {
                    phi_entries.push((c as u32, v));
                }
            }
            phi_ends.push(phi_entries.len() as u32);
        }
        // Each Gram matrix as the coefficients of the products X_a X_c, a <= c
        // (the off-diagonal ones twice, for the pair): the products any
        // integral needs, then each integral's coefficients of them.
        let coefficient = |g: &DMatrix<f64>, a: usize, c: usize| {
            let both = if a == c { 1.0 } else { 2.0 };
            both * 0.5 * (g[(a, c)] + g[(c, a)]) / (d[a] * d[c])
        };
        let products: Vec<(u32, u32)> = pairs(size)
            .filter(|&(a, c)| grams.iter().any(|g| coefficient(g, a, c) != 0.0))
            .map(|(a, c)| (a as u32, c as u32))
            .collect();
        let (mut gram_entries, mut gram_ends) = (Vec::new(), Vec::with_capacity(grams.len()));
        for g in &grams {
            for (p, &(a, c)) in products.iter().enumerate() {
                let v = coefficient(g, a as usize, c as usize);
                if v != 0.0 {
                    gram_entries.push((p as u32, v));
                }
            }
            gram_ends.push(gram_entries.len() as u32);
        }
        Propagator { h, size, phi: phi_entries, phi_ends, products, grams: gram_entries, gram_ends }
    }

    /// The scale of each coordinate of X for a step of `h`: 1 for the states,
    /// and for an input, its slope, a held value and the constant the power
    /// of two that brings the largest entry of its column of F near `ν`, the
    /// larger of the dynamics' own norm and 1/(8h).
    fn scales(&self, h: f64) -> Vec<f64> {
        let f = &self.generator;
        let size = f.nrows();
        let (nm, mk, kh) = (self.motion.len(), self.inputs.len(), self.held.len());
        let dynamics = (0..nm).map(|i| (0..nm).map(|j| f[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max);
        let nu = dynamics.max(0.125 / h);
        let power_of_two = |x: f64| if x > 0.0 && x.is_finite() { 2f64.powi(x.log2().round() as i32) } else { 1.0 };
        let column = |j: usize| (0..nm).map(|i| f[(i, j)].abs()).fold(0.0, f64::max);
        let mut d = vec![1.0; size];
        for b in 0..mk {
            let c = column(nm + b);
            d[nm + b] = if c > 0.0 { power_of_two(nu / c) } else { 1.0 };
            d[nm + mk + b] = d[nm + b] * power_of_two(nu);
        }
        for (e, de) in d.iter_mut().enumerate().skip(nm + 2 * mk).take(kh) {
            let c = column(e);
            *de = if c > 0.0 { power_of_two(nu / c) } else { 1.0 };
        }
        let c = column(size - 1);
        d[size - 1] = if c > 0.0 { power_of_two(nu / c) } else { 1.0 };
        d
    }
}

/// The probed forms against the model at points the probes did not use.
fn check(probe: &mut dyn Probe, forms: &[Form], t: f64, n: usize, m: usize, n_z: usize) -> Result<(), NotLinear> {
    let p = n + m;
    let mut z0 = vec![0.0; n_z];
    let mut z = vec![0.0; n_z];
    let zeros = vec![0.0; p];
    probe.indicators(t, &zeros[..n], &zeros[n..], &mut z0);
    // A fixed sequence in [-1, 1] (xorshift64), so that a check that fails
    // fails the same way every time.
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    let mut dx = vec![0.0; n];
    for (scale, at) in [(1e-3, t), (1.0, t), (1e3, t), (1.0, t + 1.0)] {
        let w: Vec<f64> = (0..p).map(|_| scale * next()).collect();
        probe.rates(at, &w[..n], &w[n..], &mut dx);
        for (state, f) in forms.iter().enumerate() {
            let (form, size) = f.value(&w);
            let rate = dx[state];
            if !((rate - form).abs() <= CHECK * size) {
                return Err(NotLinear::Rate { state, rate, form });
            }
        }
        probe.indicators(at, &w[..n], &w[n..], &mut z);
        if let Some(indicator) = (0..n_z).find(|&i| z[i] != z0[i]) {
            return Err(NotLinear::Indicator { indicator });
        }
    }
    Ok(())
}

/// The index pairs (a, c), a <= c, of a symmetric matrix of `size`, row by row.
fn pairs(size: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..size).flat_map(move |a| (a..size).map(move |c| (a, c)))
}

/// The matrices of one step size, their entries that are not zero: the
/// motion rows of `e^{F h}` (column, value; row `a` ends at `phi_ends[a]`),
/// the products `X_a X_c` the integrals need, and each integral's Gram
/// matrix as coefficients of those products (product, value; integral `k`
/// ends at `gram_ends[k]`).
#[derive(Debug)]
pub struct Propagator {
    h: f64,
    size: usize,
    phi: Vec<(u32, f64)>,
    phi_ends: Vec<u32>,
    products: Vec<(u32, u32)>,
    grams: Vec<(u32, f64)>,
    gram_ends: Vec<u32>,
}

/// An instance's exact stepper: the system, the propagators of the step
/// sizes met so far, and the vector `X0` of the step. Copied into an FMU
/// state the master holds already (`clone_from`), it reuses its vectors.
#[derive(Debug)]
pub struct LinearStep {
    system: Arc<LinearSystem>,
    /// In a fixed array, so that copying a stepper never allocates.
    propagators: [Option<Arc<Propagator>>; MAX_STEP_SIZES],
    x0: Vec<f64>,
    /// The products `X_a X_c` of the step (at most all pairs a <= c).
    products: Vec<f64>,
}

crate::clone_reusing!(LinearStep { system, propagators, x0, products });

impl LinearStep {
    pub fn new(system: LinearSystem) -> Self {
        let size = system.generator.nrows();
        let products = vec![0.0; size * (size + 1) / 2];
        LinearStep { system: Arc::new(system), propagators: Default::default(), x0: vec![0.0; size], products }
    }

    /// Steps `x` over `[t, t + h]` with input `j` equal to
    /// `value[j] + slope[j] (τ - t_set[j])` and the held value `c` equal to
    /// `held(c)`; false (nothing changed) when `h` is a new step size and
    /// `MAX_STEP_SIZES` are kept already.
    ///
    /// A master that steps on a grid (`t_k = t_0 + k Δ`) passes steps that
    /// differ from Δ in their last bits; a kept step size within the times'
    /// rounding of `h` (8 ε |t + h|) is taken for it, which moves the end of
    /// the step by a few units in the last place of the time.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        h: f64,
        t: f64,
        x: &mut [f64],
        value: &[f64],
        slope: &[f64],
        t_set: &[f64],
        held: impl Fn(usize) -> f64,
    ) -> bool {
        let rounding = 8.0 * f64::EPSILON * (t + h).abs();
        let kept = self.propagators.iter().position(|p| p.as_ref().is_some_and(|p| (p.h - h).abs() <= rounding));
        let slot = match kept.or_else(|| self.propagators.iter().position(Option::is_none)) {
            Some(slot) => slot,
            None => return false,
        };
        let system = &self.system;
        let prop = self.propagators[slot].get_or_insert_with(|| Arc::new(system.propagator(h)));
        let sys = &*self.system;
        let (nm, mk) = (sys.motion.len(), sys.inputs.len());
        let x0 = &mut self.x0;
        for (a, &k) in sys.motion.iter().enumerate() {
            x0[a] = x[k];
        }
        for (b, &j) in sys.inputs.iter().enumerate() {
            x0[nm + b] = value[j] + slope[j] * (t - t_set[j]);
            x0[nm + mk + b] = slope[j];
        }
        for (e, &c) in sys.held.iter().enumerate() {
            x0[nm + 2 * mk + e] = held(c);
        }
        x0[prop.size - 1] = 1.0;
        let x0 = &x0[..prop.size];
        let products = &mut self.products[..prop.products.len()];
        for (p, &(a, c)) in products.iter_mut().zip(&prop.products) {
            *p = x0[a as usize] * x0[c as usize];
        }
        let mut start = 0;
        for (&k, &end) in sys.integrals.iter().zip(&prop.gram_ends) {
            let g = &prop.grams[start..end as usize];
            x[k] += g.iter().fold(0.0, |sum, &(p, v)| sum + v * products[p as usize]);
            start = end as usize;
        }
        let mut start = 0;
        for (&k, &end) in sys.motion.iter().zip(&prop.phi_ends) {
            let row = &prop.phi[start..end as usize];
            x[k] = row.iter().fold(0.0, |sum, &(c, v)| sum + v * x0[c as usize]);
            start = end as usize;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rates written as plain functions, for the probes and for the RK4
    /// below (which integrates them without any of this module's code).
    struct Rates<F: FnMut(f64, &[f64], &[f64], &mut [f64])> {
        f: F,
        z: fn(&[f64], &[f64]) -> f64,
    }
    impl<F: FnMut(f64, &[f64], &[f64], &mut [f64])> Probe for Rates<F> {
        fn rates(&mut self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
            (self.f)(t, x, u, dx)
        }
        fn indicators(&mut self, _t: f64, x: &[f64], u: &[f64], z: &mut [f64]) {
            z.iter_mut().for_each(|z| *z = (self.z)(x, u));
        }
    }
    fn no_indicator(_x: &[f64], _u: &[f64]) -> f64 {
        1.0
    }
    /// The held values of a system that has none: never read.
    fn no_held(_c: usize) -> f64 {
        f64::NAN
    }

    /// Rates of (x, u) into dx.
    type Rhs<'a> = &'a mut dyn FnMut(&[f64], &[f64], &mut [f64]);

    /// Classic RK4 with `n` substeps over `h`, inputs on their lines.
    fn rk4(f: Rhs, x: &mut [f64], u0: &[f64], u1: &[f64], h: f64, n: usize) {
        let dt = h / n as f64;
        let len = x.len();
        let (mut k, mut y, mut u) = (vec![vec![0.0; len]; 4], vec![0.0; len], vec![0.0; u0.len()]);
        for step in 0..n {
            let t0 = step as f64 * dt;
            for (stage, (c, w)) in [(0.0, 0.0), (0.5, 0.5), (0.5, 0.5), (1.0, 1.0)].into_iter().enumerate() {
                for j in 0..len {
                    y[j] = x[j] + if stage > 0 { w * dt * k[stage - 1][j] } else { 0.0 };
                }
                for j in 0..u.len() {
                    u[j] = u0[j] + u1[j] * (t0 + c * dt);
                }
                f(&y, &u, &mut k[stage]);
            }
            for j in 0..len {
                x[j] += dt / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
            }
        }
    }

    /// A quarter car with a constant force (the affine part), a state that
    /// neither moves nor is read, an input no rate reads, and two integrals:
    /// the damping's dissipation and the work of the force (plus a linear
    /// term, so that the integrals' affine part is covered too).
    fn quarter_car(x: &[f64], u: &[f64], dx: &mut [f64]) {
        let (m_s, m_u, k, c, k_t, c_t, g0) = (300.0, 30.0, 15e3, 1e3, 180e3, 100.0, 0.7);
        let (defl, defl_dot) = (x[0] - x[2], x[1] - x[3]);
        let (tire, tire_dot) = (u[0] - x[2], u[1] - x[3]);
        let strut = k * defl + c * defl_dot;
        dx[0] = x[1];
        dx[1] = (-strut + u[2]) / m_s + g0;
        dx[2] = x[3];
        dx[3] = (strut + k_t * tire + c_t * tire_dot) / m_u;
        dx[4] = 0.0;
        dx[5] = c * defl_dot * defl_dot + c_t * tire_dot * tire_dot;
        dx[6] = u[2] * x[1] + 0.5 * u[0];
    }

    #[test]
    fn a_quarter_car_step_matches_rk4_and_leaves_out_what_nothing_reads() {
        let mut probe =
            Rates { f: |_t: f64, x: &[f64], u: &[f64], dx: &mut [f64]| quarter_car(x, u, dx), z: no_indicator };
        let sys = LinearSystem::probe(&mut probe, 0.0, 7, 4, 0, 1).expect("linear");
        assert_eq!(
            (sys.motion.clone(), sys.integrals.clone(), sys.inputs.clone()),
            (vec![0, 1, 2, 3], vec![5, 6], vec![0, 1, 2])
        );
        let u0 = [0.01, -0.2, 40.0, 3.0];
        let u1 = [-0.3, 5.0, -900.0, 1.0];
        // 1 ms: one squaring at most; 50 ms: the wheel hop (77 rad/s) makes
        // |F h| about 4, several doublings.
        for h in [1e-3, 0.05] {
            let start = [0.02, -0.3, -0.01, 0.8, 0.5, 1.0, -2.0];
            let mut exact = start;
            let mut step = LinearStep::new(LinearSystem::probe(&mut probe, 0.0, 7, 4, 0, 1).expect("linear"));
            assert!(step.step(h, 0.0, &mut exact, &u0, &u1, &[0.0; 4], no_held));
            let mut reference = start;
            rk4(&mut |x, u, dx| quarter_car(x, u, dx), &mut reference, &u0, &u1, h, 20_000);
            for j in 0..7 {
                let scale = (reference[j] - start[j]).abs().max(1e-3 * start[j].abs());
                let err = (exact[j] - reference[j]).abs() / scale;
                eprintln!(
                    "h = {h}: state {j}: exact {:.15e}, rk4 {:.15e}, error {err:.1e} of its change",
                    exact[j], reference[j]
                );
                assert!(err < 1e-10, "h = {h}, state {j}: {} against {}", exact[j], reference[j]);
            }
            assert_eq!(exact[4], start[4], "the dead state stays as it was");
        }
    }

    /// c v' = i - g v under a current on a line, with the source's energy
    /// ∫ v i and the load's ∫ g v²: v against its closed form, the load's
    /// energy against a fine Simpson sum of the closed form, and the ledger.
    #[test]
    fn an_rc_step_matches_its_closed_form_at_short_and_long_steps() {
        let (c, g) = (50e-9, 1.0 / 122e3);
        let a = g / c;
        for (h, i0, s, v0) in
            [(1e-7, 2e-6, 1e-3, 0.3), (1e-4, -5e-6, 0.02, 3.0), (5e-3, 1e-6, -1e-3, -2.0), (0.2, 3e-6, 1e-4, 1.0)]
        {
            let mut probe = Rates {
                f: |_t: f64, x: &[f64], u: &[f64], dx: &mut [f64]| {
                    dx[0] = (u[0] - g * x[0]) / c;
                    dx[1] = x[0] * u[0];
                    dx[2] = g * x[0] * x[0];
                },
                z: no_indicator,
            };
            let mut step = LinearStep::new(LinearSystem::probe(&mut probe, 0.0, 3, 1, 0, 0).expect("linear"));
            let mut x = [v0, 0.0, 0.0];
            assert!(step.step(h, 0.0, &mut x, &[i0], &[s], &[0.0], no_held));
            // c v_p' = i - g v_p for v_p = (i0 + s t)/g - s c/g².
            let v = |t: f64| (i0 + s * t) / g - s * c / (g * g) + (v0 - i0 / g + s * c / (g * g)) * (-a * t).exp();
            let n = 200_000;
            let load: f64 = (0..=n)
                .map(|k| {
                    let w = if k == 0 || k == n {
                        1.0
                    } else if k % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    w * g * v(h * k as f64 / n as f64).powi(2)
                })
                .sum::<f64>()
                * h
                / (3.0 * n as f64);
            let v_err = (x[0] - v(h)).abs() / v0.abs().max((v(h) - v0).abs());
            let load_err = (x[2] - load).abs() / load;
            // Against the energy in play: v itself is rounded to ε v, which
            // puts ε c v² into the stored energy, more than a short step moves.
            let ledger = (x[1] - 0.5 * c * (x[0] * x[0] - v0 * v0) - x[2]).abs() / (x[2] + 0.5 * c * v0 * v0);
            eprintln!("a h = {:.1e}: v off by {v_err:.1e}, load energy by {load_err:.1e}, ledger {ledger:.1e}", a * h);
            assert!(v_err < 1e-12, "a h = {}: v = {} against {}", a * h, x[0], v(h));
            assert!(load_err < 1e-10, "a h = {}: load energy {} against {load}", a * h, x[2]);
            assert!(ledger < 1e-12, "a h = {}: the ledger is off by {ledger:e}", a * h);
        }
    }

    /// piezo_stack's series mount: a charge and a force integral driven by a
    /// current held over the step (a held value, not an input: no slope) and
    /// a force on a line, and the electrical energy ∫ v i with the voltage
    /// on a line; beside it the RC node of the test above with part of its
    /// current held. Against the closed forms: q + h c, w + h F0 + s h²/2,
    /// e + c (h v0 + s_v h²/2), and the RC node's v.
    #[test]
    fn held_values_are_constants_of_the_step() {
        let (cap, g) = (9.17e-6, 1e-3);
        let mut probe = Rates {
            f: |_t: f64, x: &[f64], u: &[f64], dx: &mut [f64]| {
                // u = (force, voltage, RC input current, held stack current, held RC current)
                dx[0] = u[3];
                dx[1] = u[0];
                dx[2] = u[1] * u[3];
                dx[3] = (u[2] + u[4] - g * x[3]) / cap;
            },
            z: no_indicator,
        };
        let sys = LinearSystem::probe(&mut probe, 0.0, 4, 3, 2, 0).expect("linear");
        assert_eq!((sys.motion.clone(), sys.integrals.clone(), sys.held.clone()), (vec![0, 1, 3], vec![2], vec![0, 1]));
        let mut step = LinearStep::new(sys);
        let (f0, sf, v0, sv, i_u, s_i) = (3600.0, -2e4, 1.5, -300.0, 2e-4, 0.5);
        let held = [1.2e-3, -4e-4];
        for h in [2.5e-4, 1e-2] {
            let start = [5e-4, 10.0, 1e-3, 0.7];
            let mut x = start;
            assert!(step.step(h, 0.0, &mut x, &[f0, v0, i_u], &[sf, sv, s_i], &[0.0; 3], |c| held[c]));
            let q = start[0] + h * held[0];
            let w = start[1] + h * f0 + 0.5 * sf * h * h;
            let e = start[2] + held[0] * (h * v0 + 0.5 * sv * h * h);
            // c v' = (i0 + s t) - g v.
            let (i0, a) = (i_u + held[1], g / cap);
            let v =
                (i0 + s_i * h) / g - s_i * cap / (g * g) + (start[3] - i0 / g + s_i * cap / (g * g)) * (-a * h).exp();
            for (k, (name, want)) in [("q", q), ("w", w), ("e", e), ("v", v)].into_iter().enumerate() {
                let (got, scale) = (x[k], (want - start[k]).abs());
                eprintln!("h = {h}: {name} = {got:.15e} against {want:.15e}");
                assert!((got - want).abs() <= 1e-12 * scale, "h = {h}: {name} = {got} against {want}");
            }
        }
    }

    fn refusal(f: fn(f64, &[f64], &[f64], &mut [f64]), z: fn(&[f64], &[f64]) -> f64) -> NotLinear {
        LinearSystem::probe(&mut Rates { f, z }, 0.0, 3, 1, 0, 1).expect_err("not linear")
    }

    #[test]
    fn what_is_not_linear_is_refused_with_the_state_that_shows_it() {
        // The friction law of the strut: tanh(v / 1 mm/s), saturated at the
        // unit probes, linear-looking there, and wrong at the small points.
        let friction = refusal(
            |_t, x, _u, dx| {
                dx[0] = x[1];
                dx[1] = -(x[1] / 1e-3).tanh();
                dx[2] = 0.0;
            },
            no_indicator,
        );
        assert!(matches!(friction, NotLinear::Rate { state: 1, .. }), "{friction}");
        let cubic = refusal(|_t, x, _u, dx| dx.copy_from_slice(&[x[1], -x[0].powi(3), 0.0]), no_indicator);
        assert!(matches!(cubic, NotLinear::Rate { state: 1, .. }), "{cubic}");
        let timed = refusal(|t, x, u, dx| dx.copy_from_slice(&[x[1], -x[0] + u[0] * t.cos(), 0.0]), no_indicator);
        assert!(matches!(timed, NotLinear::Rate { state: 1, .. }), "{timed}");
        // A quadratic rate read by another: no integral.
        let read = refusal(|_t, x, _u, dx| dx.copy_from_slice(&[x[1], -x[2], x[0] * x[0]]), no_indicator);
        assert_eq!(read, NotLinear::IntegralRead { state: 2 });
        let switching = refusal(|_t, x, _u, dx| dx.copy_from_slice(&[x[1], -x[0], 0.0]), |x, _u| x[0]);
        assert_eq!(switching, NotLinear::Indicator { indicator: 0 });
        let infinite = refusal(|_t, x, _u, dx| dx.copy_from_slice(&[x[1], 1.0 / x[0], 0.0]), no_indicator);
        assert_eq!(infinite, NotLinear::NotFinite { state: 1 });
        // And the same oscillator without the defect is accepted.
        let ok = LinearSystem::probe(
            &mut Rates { f: |_t, x, u, dx| dx.copy_from_slice(&[x[1], -x[0] + u[0], x[1] * x[1]]), z: no_indicator },
            0.0,
            3,
            1,
            0,
            1,
        );
        assert!(ok.is_ok(), "{:?}", ok.err());
    }

    #[test]
    fn steps_within_the_times_rounding_share_their_matrices() {
        let mut probe =
            Rates { f: |_t: f64, x: &[f64], u: &[f64], dx: &mut [f64]| dx[0] = u[0] - x[0], z: no_indicator };
        let mut step = LinearStep::new(LinearSystem::probe(&mut probe, 0.0, 1, 1, 0, 0).expect("linear"));
        let mut x = [0.0];
        // A grid step at t = 10 s: t_grid - t differs from 1e-4 in its last bits.
        let (t, grid) = (10.0, 10.0 + 1e-4);
        assert!(step.step(1e-4, t, &mut x, &[1.0], &[0.0], &[t], no_held));
        assert!(step.step(grid - t, t, &mut x, &[1.0], &[0.0], &[t], no_held));
        assert_eq!(step.propagators.iter().flatten().count(), 1, "{} and {} are one step size", 1e-4, grid - t);
        for h in [2e-4, 3e-4, 4e-4] {
            assert!(step.step(h, t, &mut x, &[1.0], &[0.0], &[t], no_held));
        }
        let before = x;
        assert!(!step.step(5e-4, t, &mut x, &[1.0], &[0.0], &[t], no_held), "a fifth step size goes to the integrator");
        assert_eq!(x, before, "and the states are left as they were");
    }
}
