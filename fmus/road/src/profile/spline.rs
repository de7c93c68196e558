//! The table profile: a cubic spline through (time, y) rows.

use super::ProfileError;

#[derive(Clone, Debug, PartialEq)]
pub(super) struct Spline {
    pub(super) t: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) m: Vec<f64>,
}

impl Spline {
    /// Cubic spline through the rows, clamped to zero slope at both ends.
    pub(super) fn new(rows: &[(f64, f64)]) -> Result<Spline, ProfileError> {
        let n = rows.len();
        if n < 2 {
            return Err(ProfileError::TooFewRows { rows: n });
        }
        for (i, &(t, y)) in rows.iter().enumerate() {
            if !t.is_finite() || !y.is_finite() {
                return Err(ProfileError::RowNotFinite { row: i + 1, t, y });
            }
            if i > 0 && t <= rows[i - 1].0 {
                return Err(ProfileError::NotIncreasing { row: i + 1, t, previous: rows[i - 1].0 });
            }
        }
        let t: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let y: Vec<f64> = rows.iter().map(|r| r.1).collect();
        // Tridiagonal system for the knot second derivatives m (Thomas algorithm).
        let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let slope: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
        let mut sub = vec![0.0; n];
        let mut diag = vec![0.0; n];
        let mut sup = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        diag[0] = 2.0 * h[0];
        sup[0] = h[0];
        rhs[0] = 6.0 * slope[0];
        for i in 1..n - 1 {
            sub[i] = h[i - 1];
            diag[i] = 2.0 * (h[i - 1] + h[i]);
            sup[i] = h[i];
            rhs[i] = 6.0 * (slope[i] - slope[i - 1]);
        }
        sub[n - 1] = h[n - 2];
        diag[n - 1] = 2.0 * h[n - 2];
        rhs[n - 1] = -6.0 * slope[n - 2];
        for i in 1..n {
            let w = sub[i] / diag[i - 1];
            diag[i] -= w * sup[i - 1];
            rhs[i] -= w * rhs[i - 1];
        }
        let mut m = vec![0.0; n];
        m[n - 1] = rhs[n - 1] / diag[n - 1];
        for i in (0..n - 1).rev() {
            m[i] = (rhs[i] - sup[i] * m[i + 1]) / diag[i];
        }
        Ok(Spline { t, y, m })
    }

    pub(super) fn eval(&self, t: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        if t <= self.t[0] {
            return (self.y[0], 0.0, 0.0);
        }
        if t >= self.t[n - 1] {
            return (self.y[n - 1], 0.0, 0.0);
        }
        // Interval i with t[i] <= t < t[i+1].
        let i = self.t.partition_point(|&ti| ti <= t) - 1;
        let h = self.t[i + 1] - self.t[i];
        let a = (self.t[i + 1] - t) / h;
        let b = (t - self.t[i]) / h;
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let (y0, y1) = (self.y[i], self.y[i + 1]);
        let y = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let yd = (y1 - y0) / h + ((3.0 * b * b - 1.0) * m1 - (3.0 * a * a - 1.0) * m0) * h / 6.0;
        let ydd = a * m0 + b * m1;
        (y, yd, ydd)
    }
}
