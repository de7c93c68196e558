//! Bounded minimisation for the fits: a coarse grid over the box, then
//! Brent's method in one dimension or Nelder-Mead in more, from the best grid
//! point, in coordinates u in [0, 1]^k that
//! map to the bounds linearly or logarithmically (trial points are clamped to
//! the box). Few evaluations: each is a simulation.
//!
//! The bounded forms ([`minimize_bounded`], [`refine_bounded`]) pass each
//! evaluation the value above which its exact value does not matter: a grid
//! point only needs to be exact if it beats the best so far; Brent's trial
//! point if it beats its second and third best (`w`, `v`); a Nelder-Mead
//! trial point if it beats what it is compared with (the worst vertex for a
//! reflection, the reflection for an expansion, the lesser of the two for a
//! contraction). Any value above that bound takes the same branches and is
//! stored nowhere, so an evaluation that can prove it is above (a
//! simulation stopped once its error has passed it) returns that proof and
//! the search goes exactly as it would have.

pub use model_description::SearchScale;

/// One parameter's bounds and how they are searched.
#[derive(Debug, Clone, Copy)]
pub struct Dim {
    pub lo: f64,
    pub hi: f64,
    pub scale: SearchScale,
}

impl Dim {
    /// Linear bounds, logarithmic where they are positive and span more than 20x.
    pub fn new(lo: f64, hi: f64) -> Dim {
        let scale = if lo > 0.0 && hi / lo > 20.0 { SearchScale::Log } else { SearchScale::Linear };
        Dim { lo, hi, scale }
    }
    pub fn linear(lo: f64, hi: f64) -> Dim {
        Dim { lo, hi, scale: SearchScale::Linear }
    }
    pub fn x(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        match self.scale {
            SearchScale::Linear => self.lo + u * (self.hi - self.lo),
            SearchScale::Log => self.lo * (self.hi / self.lo).powf(u),
            // u = 1/2 is 0; either side, |x| from lo (next to 1/2) to hi (at 0 and 1).
            SearchScale::SignedLog => {
                let s = 2.0 * u - 1.0;
                if s == 0.0 {
                    0.0
                } else {
                    s.signum() * self.lo * (self.hi / self.lo).powf(s.abs())
                }
            }
        }
    }
    pub fn u(&self, x: f64) -> f64 {
        let u = match self.scale {
            SearchScale::Linear => (x - self.lo) / (self.hi - self.lo),
            SearchScale::Log => (x / self.lo).ln() / (self.hi / self.lo).ln(),
            SearchScale::SignedLog if x == 0.0 => 0.5,
            SearchScale::SignedLog => {
                let r = ((x.abs() / self.lo).ln() / (self.hi / self.lo).ln()).clamp(0.0, 1.0);
                0.5 + 0.5 * x.signum() * r
            }
        };
        u.clamp(0.0, 1.0)
    }
}

/// The result of a minimisation.
#[derive(Debug, Clone)]
pub struct Minimum {
    pub x: Vec<f64>,
    pub value: f64,
    pub evaluations: usize,
}

/// Grid points per dimension before Nelder-Mead (1-D: 9, 2-D: 5 x 5, more: the start only).
fn grid_points(k: usize) -> usize {
    match k {
        1 => 9,
        2 => 5,
        _ => 1,
    }
}

/// Where a minimisation stops, in the unit coordinates u.
const TOLERANCE_U: f64 = 1e-4;

/// Brent's method (golden sections and parabolic steps) on [a, b], from the
/// point x0 where f = f0, to an absolute tolerance `tol`, with at most
/// `max_evals` evaluations: (x, f(x), evaluations).
fn brent(
    mut a: f64,
    mut b: f64,
    x0: f64,
    f0: f64,
    tol: f64,
    max_evals: usize,
    f: &mut impl FnMut(f64, f64) -> f64,
) -> (f64, f64, usize) {
    const GOLDEN: f64 = 0.381_966_011_250_105;
    let (mut x, mut w, mut v) = (x0, x0, x0);
    let (mut fx, mut fw, mut fv) = (f0, f0, f0);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    let mut n = 0;
    while n < max_evals {
        let xm = 0.5 * (a + b);
        if (x - xm).abs() <= 2.0 * tol - 0.5 * (b - a) {
            break;
        }
        let mut parabolic = false;
        if e.abs() > tol {
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            let e_old = e;
            e = d;
            if p.abs() < (0.5 * q * e_old).abs() && p > q * (a - x) && p < q * (b - x) {
                d = p / q;
                let u = x + d;
                if u - a < 2.0 * tol || b - u < 2.0 * tol {
                    d = if xm >= x { tol } else { -tol };
                }
                parabolic = true;
            }
        }
        if !parabolic {
            e = if x >= xm { a - x } else { b - x };
            d = GOLDEN * e;
        }
        let u = if d.abs() >= tol { x + d } else { x + tol * d.signum() };
        // Stored as w or v unless worse than both (and distinct from x);
        // fx <= fw, fv, so above both it takes the branches of any such value.
        let bound = if w == x || v == x || v == w { f64::INFINITY } else { fw.max(fv) };
        let fu = f(u, bound);
        n += 1;
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx, n)
}

/// Minimises `f` over the box `dims` with at most `budget` evaluations
/// (grid included). `start` (in x) is evaluated too. An evaluation that fails
/// counts as +infinity.
pub fn minimize(dims: &[Dim], start: Option<&[f64]>, budget: usize, mut f: impl FnMut(&[f64]) -> f64) -> Minimum {
    minimize_bounded(dims, start, budget, |x, _| f(x))
}

/// [`minimize`], with `f(x, bound)` allowed to return any value above
/// `bound` instead of its exact value when that is above it (see the
/// module's documentation): the same search, the same result.
///
/// When every grid point scores the same (the parameter changes nothing
/// anywhere in its box: a diode's drop in a circuit without diodes) no
/// local search follows; the start (else the grid's first point) is the
/// result.
pub fn minimize_bounded(
    dims: &[Dim],
    start: Option<&[f64]>,
    budget: usize,
    mut f: impl FnMut(&[f64], f64) -> f64,
) -> Minimum {
    let k = dims.len();
    let mut evals = 0;
    let mut eval = |u: &[f64], bound: f64, evals: &mut usize| -> f64 {
        *evals += 1;
        let x: Vec<f64> = dims.iter().zip(u).map(|(d, &u)| d.x(u)).collect();
        let v = f(&x, bound);
        if v.is_finite() {
            v
        } else {
            f64::INFINITY
        }
    };
    let to_x = |u: &[f64]| -> Vec<f64> { dims.iter().zip(u).map(|(d, &u)| d.x(u)).collect() };
    if k == 0 {
        let v = eval(&[], f64::INFINITY, &mut evals);
        return Minimum { x: vec![], value: v, evaluations: evals };
    }
    // The grid (cell centres), and the start.
    let g = grid_points(k);
    let mut best_u: Vec<f64> = vec![0.5; k];
    let mut best = f64::INFINITY;
    let mut candidates: Vec<Vec<f64>> = Vec::new();
    if let Some(s) = start {
        candidates.push(dims.iter().zip(s).map(|(d, &x)| d.u(x)).collect());
    }
    if g > 1 {
        let total = g.pow(k as u32);
        for idx in 0..total {
            let mut rem = idx;
            let u: Vec<f64> = (0..k)
                .map(|_| {
                    let i = rem % g;
                    rem /= g;
                    (i as f64 + 0.5) / g as f64
                })
                .collect();
            candidates.push(u);
        }
    } else if start.is_none() {
        candidates.push(vec![0.5; k]);
    }
    let mut flat = true;
    for u in candidates {
        // Exact only where it would be the best so far.
        let v = eval(&u, best, &mut evals);
        flat &= best.is_infinite() || v == best;
        if v < best {
            best = v;
            best_u = u;
        }
    }
    if flat && g > 1 && best.is_finite() {
        return Minimum { x: to_x(&best_u), value: best, evaluations: evals };
    }
    if k == 1 && g > 1 {
        // One dimension: Brent's method in the grid cells around the best point.
        let cell = 1.0 / g as f64;
        let (a, b) = ((best_u[0] - cell).max(0.0), (best_u[0] + cell).min(1.0));
        let left = budget.saturating_sub(evals);
        let (u, v, n) = brent(a, b, best_u[0], best, TOLERANCE_U, left, &mut |u, bound| eval(&[u], bound, &mut 0));
        evals += n;
        return Minimum { x: to_x(&[u]), value: v, evaluations: evals };
    }
    // Nelder-Mead from the best point, initial edges one grid cell.
    let edge = 1.0 / g.max(2) as f64;
    let (u, v, n) =
        nelder_mead(k, best_u, best, edge, budget.saturating_sub(evals), &mut |u, bound| eval(u, bound, &mut 0));
    evals += n;
    Minimum { x: to_x(&u), value: v, evaluations: evals }
}

/// Nelder-Mead in the unit box from `u0` (where f = f0), initial edges
/// `edge`, at most `budget` evaluations: (u, f(u), evaluations).
fn nelder_mead(
    k: usize,
    u0: Vec<f64>,
    f0: f64,
    edge: f64,
    budget: usize,
    f: &mut impl FnMut(&[f64], f64) -> f64,
) -> (Vec<f64>, f64, usize) {
    const EXACT: f64 = f64::INFINITY;
    let mut evals = 0;
    let mut eval = |u: &[f64], bound: f64, evals: &mut usize| -> f64 {
        *evals += 1;
        f(u, bound)
    };
    let mut simplex: Vec<(Vec<f64>, f64)> = vec![(u0.clone(), f0)];
    for j in 0..k {
        if evals >= budget {
            break;
        }
        let mut u = u0.clone();
        u[j] = if u[j] + edge <= 1.0 { u[j] + edge } else { u[j] - edge };
        let v = eval(&u, EXACT, &mut evals);
        simplex.push((u, v));
    }
    if simplex.len() < k + 1 {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        return (simplex[0].0.clone(), simplex[0].1, evals);
    }
    let clamp = |u: Vec<f64>| -> Vec<f64> { u.into_iter().map(|x| x.clamp(0.0, 1.0)).collect() };
    while evals + 1 < budget {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let size = simplex
            .iter()
            .skip(1)
            .map(|(u, _)| u.iter().zip(&simplex[0].0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        if size < TOLERANCE_U {
            break;
        }
        let centroid: Vec<f64> =
            (0..k).map(|j| simplex[..k].iter().map(|(u, _)| u[j]).sum::<f64>() / k as f64).collect();
        let worst = simplex[k].clone();
        let along =
            |t: f64| -> Vec<f64> { clamp(centroid.iter().zip(&worst.0).map(|(c, w)| c + t * (c - w)).collect()) };
        let r = along(1.0);
        // Compared with the best, the second worst and the worst: above
        // the worst it is stored nowhere and contracts inside.
        let fr = eval(&r, worst.1, &mut evals);
        if fr < simplex[0].1 {
            let e = along(2.0);
            let fe = eval(&e, fr, &mut evals);
            simplex[k] = if fe < fr { (e, fe) } else { (r, fr) };
        } else if fr < simplex[k - 1].1 {
            simplex[k] = (r, fr);
        } else {
            let c = if fr < worst.1 { along(0.5) } else { along(-0.5) };
            let fc = eval(&c, worst.1.min(fr), &mut evals);
            if fc < worst.1.min(fr) {
                simplex[k] = (c, fc);
            } else {
                // Shrink towards the best.
                let b = simplex[0].0.clone();
                for s in simplex.iter_mut().skip(1) {
                    if evals >= budget {
                        break;
                    }
                    let u: Vec<f64> = s.0.iter().zip(&b).map(|(x, b)| b + 0.5 * (x - b)).collect();
                    let v = eval(&u, EXACT, &mut evals);
                    *s = (u, v);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    (simplex[0].0.clone(), simplex[0].1, evals)
}

/// A local refinement from `start` (in x): Nelder-Mead with initial edges
/// `edge` in the unit coordinates, at most `budget` evaluations (the start
/// included). An evaluation that fails counts as +infinity.
pub fn refine(dims: &[Dim], start: &[f64], edge: f64, budget: usize, mut f: impl FnMut(&[f64]) -> f64) -> Minimum {
    refine_bounded(dims, start, edge, budget, |x, _| f(x))
}

/// [`refine`] with bounded evaluations, as [`minimize_bounded`].
pub fn refine_bounded(
    dims: &[Dim],
    start: &[f64],
    edge: f64,
    budget: usize,
    mut f: impl FnMut(&[f64], f64) -> f64,
) -> Minimum {
    let mut eval = |u: &[f64], bound: f64| -> f64 {
        let x: Vec<f64> = dims.iter().zip(u).map(|(d, &u)| d.x(u)).collect();
        let v = f(&x, bound);
        if v.is_finite() {
            v
        } else {
            f64::INFINITY
        }
    };
    let u0: Vec<f64> = dims.iter().zip(start).map(|(d, &x)| d.u(x)).collect();
    let f0 = eval(&u0, f64::INFINITY);
    let (u, v, n) = nelder_mead(dims.len(), u0, f0, edge, budget.saturating_sub(1), &mut eval);
    Minimum { x: dims.iter().zip(&u).map(|(d, &u)| d.x(u)).collect(), value: v, evaluations: n + 1 }
}

/// The most iterations of [`least_squares`].
pub const LEAST_SQUARES_ITERATIONS: usize = 30;
/// The step in a box's unit coordinate of [`least_squares`]'s forward
/// differences.
pub const JACOBIAN_STEP_U: f64 = 1e-6;
/// The share of a step at which [`least_squares`] probes the residuals'
/// second derivative along it.
const CURVATURE_STEP: f64 = 0.1;

/// Levenberg-Marquardt on residuals r(x) (the objective is their mean
/// square) in the boxes' unit coordinates u, from `start`. `batch` returns
/// the residuals at each of several points (None where an evaluation
/// failed), so that a caller can evaluate them in parallel: per iteration
/// the k points of the Jacobian's forward differences (a step of
/// [`JACOBIAN_STEP_U`], backwards at the upper bound), then two damped
/// Gauss-Newton steps at once, damping lambda and 10 lambda on the diagonal
/// of J^T J, each with its geodesic acceleration (one more point per step,
/// a tenth of the way along it), clamped to the box (a coordinate at a
/// bound that the gradient pushes outwards held there). Without the
/// acceleration the 64 s shaker record's search crept along the valley of
/// the modal mass and the damping (201 points against 55, to the same
/// minimum). The better of the two is taken if it
/// lowers the objective (the damping then a tenth of its own), else the
/// damping is raised a hundredfold and both are tried again. It stops when
/// an iteration lowers the objective by less than a millionth of itself,
/// when no damping up to 1e10 lowers it, or after
/// [`LEAST_SQUARES_ITERATIONS`]. Only a lower objective is taken, so the
/// result is never worse than `start`. `evaluations` counts the points.
pub fn least_squares(
    dims: &[Dim],
    start: &[f64],
    mut batch: impl FnMut(&[Vec<f64>]) -> Vec<Option<Vec<f64>>>,
) -> Minimum {
    let k = dims.len();
    let to_x = |u: &[f64]| -> Vec<f64> { dims.iter().zip(u).map(|(d, &u)| d.x(u)).collect() };
    let mean_square = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64;
    let mut u: Vec<f64> = dims.iter().zip(start).map(|(d, &x)| d.u(x)).collect();
    let mut evaluations = 1;
    let Some(mut r) = batch(&[to_x(&u)]).pop().flatten().filter(|r| r.iter().all(|v| v.is_finite())) else {
        return Minimum { x: start.to_vec(), value: f64::INFINITY, evaluations };
    };
    let mut f = mean_square(&r);
    let mut lambda = 1e-3;
    for _ in 0..LEAST_SQUARES_ITERATIONS {
        let h: Vec<f64> =
            u.iter().map(|&u| if u + JACOBIAN_STEP_U <= 1.0 { JACOBIAN_STEP_U } else { -JACOBIAN_STEP_U }).collect();
        let points: Vec<Vec<f64>> = (0..k)
            .map(|j| {
                let mut v = u.clone();
                v[j] += h[j];
                to_x(&v)
            })
            .collect();
        let columns = batch(&points);
        evaluations += k;
        let mut jac = nalgebra::DMatrix::<f64>::zeros(r.len(), k);
        for (j, c) in columns.into_iter().enumerate() {
            match c {
                Some(c) if c.len() == r.len() && c.iter().all(|v| v.is_finite()) => {
                    for (i, (a, b)) in c.iter().zip(&r).enumerate() {
                        jac[(i, j)] = (a - b) / h[j];
                    }
                }
                _ => return Minimum { x: to_x(&u), value: f, evaluations },
            }
        }
        let a = jac.transpose() * &jac;
        let g = jac.transpose() * nalgebra::DVector::from_column_slice(&r);
        let largest = (0..k).map(|j| a[(j, j)]).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
        // A coordinate at a bound that the gradient pushes outwards is held
        // there (its row and column out of the step), so that the others
        // take the step that is best with it held.
        let held: Vec<bool> = (0..k).map(|j| (u[j] <= 0.0 && g[j] > 0.0) || (u[j] >= 1.0 && g[j] < 0.0)).collect();
        let solve = |lambda: f64, rhs: &nalgebra::DVector<f64>| -> Option<nalgebra::DVector<f64>> {
            let (mut m, mut rhs) = (a.clone(), rhs.clone());
            for j in 0..k {
                m[(j, j)] += lambda * a[(j, j)].max(1e-12 * largest);
            }
            for j in (0..k).filter(|&j| held[j]) {
                m.row_mut(j).fill(0.0);
                m.column_mut(j).fill(0.0);
                m[(j, j)] = 1.0;
                rhs[j] = 0.0;
            }
            Some(nalgebra::Cholesky::new(m)?.solve(&rhs))
        };
        let shifted = |d: &nalgebra::DVector<f64>, t: f64| -> Vec<f64> {
            u.iter().zip(d.iter()).map(|(u, d)| (u + t * d).clamp(0.0, 1.0)).collect()
        };
        // The damped Gauss-Newton step v, then its geodesic acceleration
        // (Transtrum and Sethna): the residuals' second derivative along v
        // from one more point, r'' = 2/h ((r(u + h v) - r) / h - J v), gives
        // the correction a = -(J^T J + D)^-1 J^T r'', and the trial point
        // is u + v + a/2 where |a| <= 3/2 |v| (else u + v). It follows a
        // curved valley that the straight step leaves after a short way.
        let step = |lambda: f64| -> Option<nalgebra::DVector<f64>> { solve(lambda, &g).map(|d| -d) };
        let accelerated = |lambda: f64, v: &nalgebra::DVector<f64>, rh: &[f64]| -> Vec<f64> {
            let jv = &jac * v;
            let second: Vec<f64> = rh
                .iter()
                .zip(&r)
                .zip(jv.iter())
                .map(|((p, r), jv)| 2.0 / CURVATURE_STEP * ((p - r) / CURVATURE_STEP - jv))
                .collect();
            let rhs = jac.transpose() * nalgebra::DVector::from_column_slice(&second);
            match solve(lambda, &rhs) {
                Some(acc) if acc.norm() <= 1.5 * v.norm() => shifted(&(v - 0.5 * acc), 1.0),
                _ => shifted(v, 1.0),
            }
        };
        let mut improvement = None;
        while lambda <= 1e10 {
            let steps: Vec<(f64, nalgebra::DVector<f64>)> =
                [lambda, 10.0 * lambda].into_iter().filter_map(|l| step(l).map(|v| (l, v))).collect();
            let probes = batch(&steps.iter().map(|(_, v)| to_x(&shifted(v, CURVATURE_STEP))).collect::<Vec<_>>());
            evaluations += steps.len();
            let tried: Vec<(f64, Vec<f64>)> = steps
                .iter()
                .zip(probes)
                .map(|((l, v), p)| match p.filter(|p| p.len() == r.len() && p.iter().all(|x| x.is_finite())) {
                    Some(p) => (*l, accelerated(*l, v, &p)),
                    None => (*l, shifted(v, 1.0)),
                })
                .collect();
            let runs = batch(&tried.iter().map(|(_, v)| to_x(v)).collect::<Vec<_>>());
            evaluations += tried.len();
            let best = tried
                .into_iter()
                .zip(runs)
                .filter_map(|((l, v), r)| {
                    r.filter(|r| r.len() == jac.nrows() && r.iter().all(|x| x.is_finite()))
                        .map(|r| (mean_square(&r), l, v, r))
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match best {
                Some((fv, l, v, rv)) if fv < f => {
                    improvement = Some((f - fv) / f);
                    (f, u, r) = (fv, v, rv);
                    lambda = (0.1 * l).max(1e-9);
                    break;
                }
                _ => lambda *= 100.0,
            }
        }
        if improvement.is_none_or(|d| d < 1e-6) {
            break;
        }
    }
    Minimum { x: to_x(&u), value: f, evaluations }
}

/// `n` points of a Latin hypercube in [0, 1]^k (one per stratum in every
/// coordinate, strata paired by a seeded shuffle; points at stratum centres).
pub fn latin_hypercube(k: usize, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(1);
    let mut next = move || {
        // SplitMix64.
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let mut columns: Vec<Vec<usize>> = Vec::with_capacity(k);
    for _ in 0..k {
        let mut p: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = (next() % (i as u64 + 1)) as usize;
            p.swap(i, j);
        }
        columns.push(p);
    }
    (0..n).map(|i| (0..k).map(|j| (columns[j][i] as f64 + 0.5) / n as f64).collect()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exponential decay y = a exp(-b t) fitted by [`least_squares`]
    /// from far off (a 30 times off in a log box, b twice): without noise it
    /// ends at the truth; with a truth outside the box, at the bound, and
    /// never above its start's objective.
    #[test]
    fn least_squares_finds_a_decay_and_stops_at_the_box() {
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.05).collect();
        let model = |x: &[f64]| -> Vec<f64> { t.iter().map(|t| x[0] * (-x[1] * t).exp()).collect() };
        let truth = [2.5, 0.7];
        let y = model(&truth);
        let residuals = |x: &[f64]| -> Vec<f64> { model(x).iter().zip(&y).map(|(m, y)| y - m).collect() };
        let mean_square = |x: &[f64]| residuals(x).iter().map(|r| r * r).sum::<f64>() / t.len() as f64;
        let batch =
            |points: &[Vec<f64>]| -> Vec<Option<Vec<f64>>> { points.iter().map(|x| Some(residuals(x))).collect() };
        let dims = [Dim::new(1e-2, 1e2), Dim::new(0.0, 5.0)];
        let m = least_squares(&dims, &[0.08, 1.4], batch);
        assert!((m.x[0] / truth[0] - 1.0).abs() < 1e-6, "{m:?}");
        assert!((m.x[1] / truth[1] - 1.0).abs() < 1e-6, "{m:?}");
        assert!(m.value < 1e-12, "{m:?}");
        assert!(m.evaluations < 120, "{m:?}");
        // b's box ends at 0.5, below the truth: b ends there, and a is the
        // best a for it, which the objective's derivative in a says (zero).
        let dims = [Dim::new(1e-2, 1e2), Dim::new(0.0, 0.5)];
        let start = [0.08, 0.1];
        let m = least_squares(&dims, &start, batch);
        assert!((m.x[1] - 0.5).abs() < 1e-9, "{m:?}");
        let da = 1e-6 * m.x[0];
        let slope = (mean_square(&[m.x[0] + da, 0.5]) - mean_square(&[m.x[0] - da, 0.5])) / (2.0 * da);
        assert!(slope.abs() < 1e-6 * mean_square(&m.x) / m.x[0], "{m:?}, slope {slope}");
        assert!(m.value <= mean_square(&start), "{m:?}");
        // A failed first evaluation returns the start, unscored.
        let m = least_squares(&dims, &start, |p: &[Vec<f64>]| vec![None; p.len()]);
        assert_eq!((m.x, m.value, m.evaluations), (start.to_vec(), f64::INFINITY, 1));
    }

    #[test]
    fn finds_a_minimum_in_log_and_linear_coordinates() {
        let dims = [Dim::new(1e2, 1e8), Dim::new(-1.0, 1.0)];
        let m = minimize(&dims, None, 200, |x| ((x[0] / 3.1e5).ln()).powi(2) + (x[1] - 0.3).powi(2));
        assert!((m.x[0] / 3.1e5 - 1.0).abs() < 1e-2, "{:?}", m);
        assert!((m.x[1] - 0.3).abs() < 1e-2, "{:?}", m);
        let m = minimize(&[Dim::new(0.0, 1.0)], None, 40, |x| (x[0] - 0.77).powi(2));
        assert!((m.x[0] - 0.77).abs() < 1e-3, "{:?}", m);
    }

    #[test]
    fn one_dimension_converges_in_few_evaluations() {
        // A smooth minimum inside the box: the grid (9) and a handful of
        // parabolic steps; a minimum on the bound: golden sections to it.
        let mut n = 0;
        let m = minimize(&[Dim::new(1.0, 5e3)], None, 40, |x| {
            n += 1;
            ((x[0] / 150.0).ln()).powi(2) + 0.3
        });
        assert!((m.x[0] / 150.0 - 1.0).abs() < 1e-3, "{m:?}");
        assert!(n <= 22 && m.evaluations == n, "{n} evaluations");
        let m = minimize(&[Dim::new(0.0, 2.0)], None, 40, |x| x[0] + 1.0);
        assert!(m.x[0] < 1e-3 && m.evaluations <= 40, "{m:?}");
    }

    /// A bumpy function with several local minima, in any dimension.
    fn bumpy(x: &[f64]) -> f64 {
        x.iter().enumerate().map(|(j, v)| (v - 0.3 - 0.1 * j as f64).powi(2) + 0.05 * (17.0 * v).cos()).sum::<f64>()
    }

    /// Runs a search twice, exactly and with every value above its bound
    /// replaced by a value just above the bound (as a stopped simulation
    /// returns its lower bound): the same points, in the same order, and
    /// the same minimum.
    fn same_search(search: impl Fn(&mut dyn FnMut(&[f64], f64) -> f64) -> Minimum) {
        let (mut exact_points, mut bounded_points) = (Vec::new(), Vec::new());
        let mut bounded_away = 0;
        let exact = search(&mut |x, _| {
            exact_points.push(x.to_vec());
            bumpy(x)
        });
        let bounded = search(&mut |x, bound| {
            bounded_points.push(x.to_vec());
            let v = bumpy(x);
            if v > bound {
                bounded_away += 1;
                bound + 1e-9 * bound.abs().max(1.0)
            } else {
                v
            }
        });
        assert_eq!(exact_points, bounded_points);
        assert_eq!((exact.x, exact.value, exact.evaluations), (bounded.x, bounded.value, bounded.evaluations));
        assert!(bounded_away >= 1, "{bounded_away} of {} evaluations above the bound", exact_points.len());
    }

    #[test]
    fn a_bounded_search_takes_the_same_path() {
        let one = [Dim::new(-1.0, 1.0)];
        let two = [Dim::new(-1.0, 1.0), Dim::new(1e-3, 10.0)];
        let three = [Dim::new(-1.0, 1.0), Dim::new(-2.0, 2.0), Dim::new(0.0, 1.0)];
        same_search(|f| minimize_bounded(&one, None, 30, f));
        same_search(|f| minimize_bounded(&[Dim::new(1e-3, 1e3)], None, 40, f));
        same_search(|f| minimize_bounded(&[Dim::new(-3.0, 7.0)], None, 40, f));
        same_search(|f| minimize_bounded(&[Dim::new(0.01, 0.4)], None, 40, f));
        same_search(|f| minimize_bounded(&one, Some(&[0.9]), 30, f));
        same_search(|f| minimize_bounded(&two, None, 60, f));
        same_search(|f| minimize_bounded(&three, Some(&[0.0, 0.0, 0.5]), 90, f));
        same_search(|f| refine_bounded(&three, &[0.5, -1.0, 0.2], 0.1, 90, f));
    }

    #[test]
    fn a_parameter_that_changes_nothing_is_not_searched() {
        let mut n = 0;
        let m = minimize(&[Dim::new(1e-2, 2.0)], Some(&[0.7]), 30, |_| {
            n += 1;
            0.25
        });
        assert_eq!((n, m.evaluations, m.value), (10, 10, 0.25));
        assert!((m.x[0] - 0.7).abs() < 1e-12, "{m:?}");
        // One grid point that differs: the search goes on.
        let mut n = 0;
        minimize(&[Dim::new(1e-2, 2.0)], None, 30, |x| {
            n += 1;
            if x[0] > 1.0 {
                0.2
            } else {
                0.25
            }
        });
        assert!(n > 9, "{n}");
    }

    #[test]
    fn a_signed_log_box_holds_both_signs_and_zero() {
        let d = Dim { lo: 1.0, hi: 1e8, scale: SearchScale::SignedLog };
        assert_eq!((d.x(0.0), d.x(0.5), d.x(1.0)), (-1e8, 0.0, 1e8));
        assert!((d.x(0.75) / 1e4 - 1.0).abs() < 1e-12 && (d.x(0.25) / -1e4 - 1.0).abs() < 1e-12);
        for x in [-3.7e6, -2.0, 0.0, 5.5, 1.2e3, 9.9e7] {
            assert!((d.x(d.u(x)) - x).abs() <= 1e-9 * x.abs(), "{x}: u {} x {}", d.u(x), d.x(d.u(x)));
        }
        // Magnitudes below lo are at the centre; beyond hi, at the ends.
        assert_eq!((d.u(1e-3), d.u(-1e9), d.u(1e9)), (0.5, 0.0, 1.0));
        // Minima of either sign, off the grid points, to the tolerance in u
        // (1e-4 of a box of 2 x 8 decades: 0.37 % in x).
        for target in [-2.3e5, 7.0e2] {
            let m = minimize(&[d], None, 60, |x| ((x[0] - target) / target).powi(2));
            assert!((m.x[0] / target - 1.0).abs() < 4e-3, "{target}: {m:?}");
        }
    }
}
