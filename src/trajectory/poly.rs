//! [`JointTrajectory`]: piecewise polynomials in time, one per joint, degree ≤ 5 per segment.
//!
//! Every segment k covers [t_k, t_{k+1}] and stores, per joint, six coefficients of the power
//! basis in the local time τ = t − t_k: q(t) = Σ_j c_j τ^j. Local time keeps the coefficients
//! well scaled however far the trajectory is from t = 0.

use crate::settings;
use thiserror::Error;

/// Number of power-basis coefficients per joint and segment (degree ≤ 5).
const NC: usize = 6;

/// Problems with the data a trajectory is built from (lengths, times, values).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrajectoryError {
    /// No joint names were given.
    #[error("a trajectory needs at least one joint")]
    NoJoints,
    /// Fewer than two points.
    #[error("a trajectory needs at least 2 points, got {0}")]
    TooFewPoints(usize),
    /// A data vector has the wrong length.
    #[error("{what} of point {index} has {got} values, expected {expected} (one per joint)")]
    WrongLength {
        /// What the vector holds (`positions`, `velocities`, ...).
        what: &'static str,
        /// Point index (0-based), or the end index for end conditions.
        index: usize,
        /// Expected length (the number of joints, or the number of points for `times`).
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A time is NaN or infinite.
    #[error("time of point {index} is {value}, expected a finite number of seconds")]
    NonFiniteTime {
        /// Point index (0-based).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A time outside the range trajectories may span, or two times closer than the shortest step
    /// (their velocities and the certificate's bounds would overflow).
    #[error(
        "time of point {index} is {t_s:e} s: expected |t| ≤ {max_s:e} s and at least {min_step_s:e} s after the previous point"
    )]
    TimeOutOfRange {
        /// Point index (0-based).
        index: usize,
        /// This time (s).
        t_s: f64,
        /// [`crate::settings::MAX_TRAJECTORY_TIME_S`].
        max_s: f64,
        /// [`crate::settings::MIN_TRAJECTORY_STEP_S`].
        min_step_s: f64,
    },
    /// Times are not strictly increasing.
    #[error(
        "time of point {index} is {t_s} s, not after the previous point's {prev_s} s: times must be strictly increasing"
    )]
    NonIncreasingTime {
        /// Point index (0-based).
        index: usize,
        /// Previous time (s).
        prev_s: f64,
        /// This time (s).
        t_s: f64,
    },
    /// A position, velocity or acceleration is NaN or infinite.
    #[error("{what} of point {index} for joint `{joint}` is {value}, expected a finite number")]
    NonFiniteValue {
        /// What the value is (`positions`, `velocities`, ...).
        what: &'static str,
        /// Point index (0-based).
        index: usize,
        /// Joint name.
        joint: String,
        /// The offending value.
        value: f64,
    },
}

/// A commanded joint trajectory: per joint a piecewise polynomial of degree ≤ 5 in time,
/// with segments between the knots t_0 < t_1 < … < t_K (s). Positions are in rad (revolute)
/// or m (prismatic), in chain order.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTrajectory {
    names: Vec<String>,
    knots_s: Vec<f64>,
    /// `coeffs[seg * dof + joint]`: power-basis coefficients in τ = t − t_seg.
    coeffs: Vec<[f64; NC]>,
    scheme: String,
}

/// Validated input shared by every constructor: times and per-point rows.
/// Whether a trajectory time `t_s` after `prev_s` (if any) lies in the range trajectories may
/// span: |t| ≤ [`settings::MAX_TRAJECTORY_TIME_S`], at least [`settings::MIN_TRAJECTORY_STEP_S`]
/// after the previous time.
pub fn time_in_range(prev_s: Option<f64>, t_s: f64) -> bool {
    t_s.abs() <= settings::MAX_TRAJECTORY_TIME_S && prev_s.is_none_or(|p| t_s - p >= settings::MIN_TRAJECTORY_STEP_S)
}

fn validate(names: &[String], times_s: &[f64], rows: &[(&'static str, &[Vec<f64>])]) -> Result<(), TrajectoryError> {
    if names.is_empty() {
        return Err(TrajectoryError::NoJoints);
    }
    if times_s.len() < 2 {
        return Err(TrajectoryError::TooFewPoints(times_s.len()));
    }
    for (i, &t) in times_s.iter().enumerate() {
        if !t.is_finite() {
            return Err(TrajectoryError::NonFiniteTime { index: i, value: t });
        }
        if i > 0 && t <= times_s[i - 1] {
            return Err(TrajectoryError::NonIncreasingTime {
                index: i,
                prev_s: times_s[i - 1],
                t_s: t,
            });
        }
        if !time_in_range(i.checked_sub(1).map(|p| times_s[p]), t) {
            return Err(TrajectoryError::TimeOutOfRange {
                index: i,
                t_s: t,
                max_s: settings::MAX_TRAJECTORY_TIME_S,
                min_step_s: settings::MIN_TRAJECTORY_STEP_S,
            });
        }
    }
    let dof = names.len();
    for &(what, data) in rows {
        if data.len() != times_s.len() {
            return Err(TrajectoryError::WrongLength {
                what,
                index: data.len().min(times_s.len()),
                expected: times_s.len(),
                got: data.len(),
            });
        }
        check_rows(names, what, data, dof)?;
    }
    Ok(())
}

fn check_rows(names: &[String], what: &'static str, data: &[Vec<f64>], dof: usize) -> Result<(), TrajectoryError> {
    for (i, row) in data.iter().enumerate() {
        if row.len() != dof {
            return Err(TrajectoryError::WrongLength {
                what,
                index: i,
                expected: dof,
                got: row.len(),
            });
        }
        if let Some((j, &v)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(TrajectoryError::NonFiniteValue {
                what,
                index: i,
                joint: names[j].clone(),
                value: v,
            });
        }
    }
    Ok(())
}

/// Solves a tridiagonal system (Thomas algorithm) in place: `sub[i]·x[i−1] + diag[i]·x[i] +
/// sup[i]·x[i+1] = rhs[i]`; the result overwrites `rhs`. The spline systems are strictly
/// diagonally dominant, so no pivoting is needed.
fn solve_tridiagonal(sub: &[f64], diag: &mut [f64], sup: &[f64], rhs: &mut [f64]) {
    let n = diag.len();
    for i in 1..n {
        let m = sub[i] / diag[i - 1];
        diag[i] -= m * sup[i - 1];
        rhs[i] -= m * rhs[i - 1];
    }
    rhs[n - 1] /= diag[n - 1];
    for i in (0..n - 1).rev() {
        rhs[i] = (rhs[i] - sup[i] * rhs[i + 1]) / diag[i];
    }
}

/// End condition of a cubic spline.
#[derive(Clone, Copy)]
enum CubicEnd<'a> {
    /// q'' = 0 at both ends.
    Natural,
    /// Given q' at the start and the end.
    Clamped(&'a [f64], &'a [f64]),
}

/// Binomial coefficients C(n, k) for n ≤ 5.
const BINOM: [[f64; NC]; NC] = [
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, 2.0, 1.0, 0.0, 0.0, 0.0],
    [1.0, 3.0, 3.0, 1.0, 0.0, 0.0],
    [1.0, 4.0, 6.0, 4.0, 1.0, 0.0],
    [1.0, 5.0, 10.0, 10.0, 5.0, 1.0],
];

/// (j+1)⋯(j+r) at [r][j] (r ≤ 2): the factor of c_{j+r} in the r-th derivative's coefficient j.
const FALLING: [[f64; NC]; 3] = [
    [1.0; NC],
    [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
    [2.0, 6.0, 12.0, 20.0, 30.0, 42.0],
];

/// C(i, k)/C(m, k) at [m][i][k] (k ≤ i ≤ m ≤ 5): the power-to-Bernstein factors of degree m.
const POWER_TO_BERNSTEIN: [[[f64; NC]; NC]; NC] = {
    let mut t = [[[0.0; NC]; NC]; NC];
    let mut m = 0;
    while m < NC {
        let mut i = 0;
        while i <= m {
            let mut k = 0;
            while k <= i {
                t[m][i][k] = BINOM[i][k] / BINOM[m][k];
                k += 1;
            }
            i += 1;
        }
        m += 1;
    }
    t
};

impl JointTrajectory {
    fn from_segments(names: Vec<String>, knots_s: Vec<f64>, coeffs: Vec<[f64; NC]>, scheme: String) -> Self {
        debug_assert_eq!(coeffs.len(), (knots_s.len() - 1) * names.len());
        Self {
            names,
            knots_s,
            coeffs,
            scheme,
        }
    }

    fn cubic_spline(
        names: Vec<String>,
        times_s: &[f64],
        positions: &[Vec<f64>],
        end: CubicEnd<'_>,
    ) -> Result<Self, TrajectoryError> {
        validate(&names, times_s, &[("positions", positions)])?;
        let dof = names.len();
        if let CubicEnd::Clamped(v0, v1) = end {
            for (v, index) in [(v0, 0), (v1, times_s.len() - 1)] {
                if v.len() != dof {
                    return Err(TrajectoryError::WrongLength {
                        what: "end velocities",
                        index,
                        expected: dof,
                        got: v.len(),
                    });
                }
                if let Some((j, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                    let joint = names[j].clone();
                    return Err(TrajectoryError::NonFiniteValue {
                        what: "end velocities",
                        index,
                        joint,
                        value,
                    });
                }
            }
        }
        let n = times_s.len();
        let h: Vec<f64> = times_s.windows(2).map(|w| w[1] - w[0]).collect();
        let mut coeffs = vec![[0.0; NC]; (n - 1) * dof];
        let (mut sub, mut diag, mut sup, mut m) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for j in 0..dof {
            let q = |i: usize| positions[i][j];
            let slope = |i: usize| (q(i + 1) - q(i)) / h[i];
            // Second derivatives M_i from continuity of q' at the interior knots.
            for i in 1..n - 1 {
                sub[i] = h[i - 1];
                diag[i] = 2.0 * (h[i - 1] + h[i]);
                sup[i] = h[i];
                m[i] = 6.0 * (slope(i) - slope(i - 1));
            }
            match end {
                CubicEnd::Natural => {
                    (diag[0], sup[0], m[0]) = (1.0, 0.0, 0.0);
                    (sub[n - 1], diag[n - 1], m[n - 1]) = (0.0, 1.0, 0.0);
                }
                CubicEnd::Clamped(v0, v1) => {
                    (diag[0], sup[0], m[0]) = (2.0 * h[0], h[0], 6.0 * (slope(0) - v0[j]));
                    (sub[n - 1], diag[n - 1], m[n - 1]) = (h[n - 2], 2.0 * h[n - 2], 6.0 * (v1[j] - slope(n - 2)));
                }
            }
            solve_tridiagonal(&sub, &mut diag, &sup, &mut m);
            for i in 0..n - 1 {
                let hi = h[i];
                coeffs[i * dof + j] = [
                    q(i),
                    slope(i) - hi * (2.0 * m[i] + m[i + 1]) / 6.0,
                    m[i] / 2.0,
                    (m[i + 1] - m[i]) / (6.0 * hi),
                    0.0,
                    0.0,
                ];
            }
        }
        let kind = match end {
            CubicEnd::Natural => "natural",
            CubicEnd::Clamped(..) => "clamped",
        };
        let scheme = format!("{kind} cubic spline through {n} knots");
        Ok(Self::from_segments(names, times_s.to_vec(), coeffs, scheme))
    }

    /// Natural cubic spline (C², q'' = 0 at both ends) through `positions[i]` at `times_s[i]`;
    /// `positions[i]` holds one value per joint in the order of `names`.
    pub fn natural_cubic(names: Vec<String>, times_s: &[f64], positions: &[Vec<f64>]) -> Result<Self, TrajectoryError> {
        Self::cubic_spline(names, times_s, positions, CubicEnd::Natural)
    }

    /// Clamped cubic spline (C²) through the points with q̇ = `start_velocity` at the first
    /// and `end_velocity` at the last point. Reproduces any cubic polynomial exactly.
    pub fn clamped_cubic(
        names: Vec<String>,
        times_s: &[f64],
        positions: &[Vec<f64>],
        start_velocity: &[f64],
        end_velocity: &[f64],
    ) -> Result<Self, TrajectoryError> {
        Self::cubic_spline(
            names,
            times_s,
            positions,
            CubicEnd::Clamped(start_velocity, end_velocity),
        )
    }

    /// Piecewise linear interpolation of the points (C⁰).
    pub fn piecewise_linear(
        names: Vec<String>,
        times_s: &[f64],
        positions: &[Vec<f64>],
    ) -> Result<Self, TrajectoryError> {
        validate(&names, times_s, &[("positions", positions)])?;
        let dof = names.len();
        let n = times_s.len();
        let mut coeffs = Vec::with_capacity((n - 1) * dof);
        for i in 0..n - 1 {
            let h = times_s[i + 1] - times_s[i];
            for (&a, &b) in positions[i].iter().zip(&positions[i + 1]) {
                coeffs.push([a, (b - a) / h, 0.0, 0.0, 0.0, 0.0]);
            }
        }
        let scheme = format!("piecewise linear through {n} points");
        Ok(Self::from_segments(names, times_s.to_vec(), coeffs, scheme))
    }

    /// Cubic Hermite interpolation (C¹) of positions and velocities at the points.
    pub fn cubic_hermite(
        names: Vec<String>,
        times_s: &[f64],
        positions: &[Vec<f64>],
        velocities: &[Vec<f64>],
    ) -> Result<Self, TrajectoryError> {
        validate(&names, times_s, &[("positions", positions), ("velocities", velocities)])?;
        let dof = names.len();
        let n = times_s.len();
        let mut coeffs = Vec::with_capacity((n - 1) * dof);
        for i in 0..n - 1 {
            let h = times_s[i + 1] - times_s[i];
            for j in 0..dof {
                let (q0, q1, v0, v1) = (
                    positions[i][j],
                    positions[i + 1][j],
                    velocities[i][j],
                    velocities[i + 1][j],
                );
                let d = q1 - q0;
                coeffs.push([
                    q0,
                    v0,
                    (3.0 * d / h - 2.0 * v0 - v1) / h,
                    (-2.0 * d / h + v0 + v1) / (h * h),
                    0.0,
                    0.0,
                ]);
            }
        }
        let scheme = format!("cubic Hermite through {n} points (positions and velocities)");
        Ok(Self::from_segments(names, times_s.to_vec(), coeffs, scheme))
    }

    /// Quintic Hermite interpolation (C²) of positions, velocities and accelerations.
    pub fn quintic_hermite(
        names: Vec<String>,
        times_s: &[f64],
        positions: &[Vec<f64>],
        velocities: &[Vec<f64>],
        accelerations: &[Vec<f64>],
    ) -> Result<Self, TrajectoryError> {
        validate(
            &names,
            times_s,
            &[
                ("positions", positions),
                ("velocities", velocities),
                ("accelerations", accelerations),
            ],
        )?;
        let dof = names.len();
        let n = times_s.len();
        let mut coeffs = Vec::with_capacity((n - 1) * dof);
        for i in 0..n - 1 {
            let h = times_s[i + 1] - times_s[i];
            let (h2, h3) = (h * h, h * h * h);
            for j in 0..dof {
                let (q0, q1) = (positions[i][j], positions[i + 1][j]);
                let (v0, v1) = (velocities[i][j], velocities[i + 1][j]);
                let (a0, a1) = (accelerations[i][j], accelerations[i + 1][j]);
                let d = q1 - q0;
                // The unique quintic matching (q, q̇, q̈) at both ends of [0, h].
                coeffs.push([
                    q0,
                    v0,
                    0.5 * a0,
                    (20.0 * d - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h2) / (2.0 * h3),
                    (-30.0 * d + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h2) / (2.0 * h3 * h),
                    (12.0 * d - 6.0 * (v1 + v0) * h - (a0 - a1) * h2) / (2.0 * h3 * h2),
                ]);
            }
        }
        let scheme = format!("quintic Hermite through {n} points (positions, velocities and accelerations)");
        Ok(Self::from_segments(names, times_s.to_vec(), coeffs, scheme))
    }

    /// Replaces the human-readable description of the interpolation scheme (for reports).
    pub fn with_scheme(mut self, scheme: impl Into<String>) -> Self {
        self.scheme = scheme.into();
        self
    }

    /// Joint names in chain order.
    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.names.len()
    }

    /// First knot time (s).
    pub fn t_start_s(&self) -> f64 {
        self.knots_s[0]
    }

    /// Last knot time (s).
    pub fn t_end_s(&self) -> f64 {
        self.knots_s[self.knots_s.len() - 1]
    }

    /// All segment boundaries, both ends included (s).
    pub fn knots_s(&self) -> &[f64] {
        &self.knots_s
    }

    /// Human-readable interpolation scheme, e.g. "natural cubic spline through 12 knots".
    pub fn scheme(&self) -> &str {
        &self.scheme
    }

    /// Segment index containing t (already clamped): the last k with t_k ≤ t, at most K − 1.
    #[inline]
    fn segment(&self, t: f64) -> usize {
        let k = self.knots_s.len() - 1;
        // Binary search over the interior knots t_1..t_{K-1}.
        self.knots_s[1..k].partition_point(|&x| x <= t)
    }

    #[inline]
    fn clamp(&self, t: f64) -> f64 {
        t.max(self.t_start_s()).min(self.t_end_s())
    }

    /// q, q̇, q̈ at t (t clamped to [t_start, t_end]); each slice has `dof()` entries.
    /// Allocation-free; the segment is found by binary search. At an interior knot the
    /// segment starting there is used.
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let t = self.clamp(t);
        let seg = self.segment(t);
        let tau = t - self.knots_s[seg];
        let dof = self.dof();
        for (j, c) in self.coeffs[seg * dof..(seg + 1) * dof].iter().enumerate() {
            q[j] = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))));
            qd[j] = c[1] + tau * (2.0 * c[2] + tau * (3.0 * c[3] + tau * (4.0 * c[4] + tau * 5.0 * c[5])));
            qdd[j] = 2.0 * c[2] + tau * (6.0 * c[3] + tau * (12.0 * c[4] + tau * 20.0 * c[5]));
        }
    }

    /// q at t (t clamped to [t_start, t_end]). Allocation-free.
    pub fn position(&self, t: f64, q: &mut [f64]) {
        let t = self.clamp(t);
        let seg = self.segment(t);
        let tau = t - self.knots_s[seg];
        let dof = self.dof();
        for (j, c) in self.coeffs[seg * dof..(seg + 1) * dof].iter().enumerate() {
            q[j] = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))));
        }
    }

    /// Rigorous upper bound on sup_{t ∈ [ta, tb]} |q̇_k(t)| for each joint k, into `out[k]`.
    ///
    /// The interval is clamped to [t_start, t_end] (as [`eval`](Self::eval) clamps t). On each
    /// polynomial piece touching [ta, tb], the derivative (degree ≤ 4) is re-expressed on the
    /// sub-interval in the Bernstein basis; by the convex-hull property its values lie between
    /// the smallest and largest Bernstein coefficient, so max |b_i| bounds |q̇|.
    ///
    /// Floating point: the sub-interval is widened by a few ulps of t (the rounding of the local
    /// time τ = t − t_k in `eval`), and 64 ε times the same computation done in absolute values
    /// is added. That term dominates the rounding of this computation and of `eval`'s Horner
    /// scheme (whose error is at most 8 ε Σ|d_j||τ|^j), so the bound never underestimates what
    /// `eval` returns. Pieces that only touch [ta, tb] at a knot are included (q̇ may jump there
    /// for C⁰ trajectories). Allocation-free.
    pub fn velocity_bound(&self, ta: f64, tb: f64, out: &mut [f64]) {
        self.derivative_bound::<1>(ta, tb, out);
    }

    /// Rigorous upper bound on sup_{t ∈ [ta, tb]} |q̈_k(t)| for each joint k, into `out[k]`: as
    /// [`velocity_bound`](Self::velocity_bound), with the second derivative (degree ≤ 3).
    pub fn acceleration_bound(&self, ta: f64, tb: f64, out: &mut [f64]) {
        self.derivative_bound::<2>(ta, tb, out);
    }

    /// The bound of the derivative of order `ORDER` (1 or 2) over [ta, tb].
    fn derivative_bound<const ORDER: usize>(&self, ta: f64, tb: f64, out: &mut [f64]) {
        let dof = self.dof();
        let (ta, tb) = if ta <= tb { (ta, tb) } else { (tb, ta) };
        let (ta, tb) = (self.clamp(ta), self.clamp(tb));
        out[..dof].fill(0.0);
        let k_segments = self.knots_s.len() - 1;
        // First piece whose closed interval contains ta: include the previous piece when ta is its end knot.
        let mut seg = self.segment(ta);
        if seg > 0 && self.knots_s[seg] == ta {
            seg -= 1;
        }
        while seg < k_segments && self.knots_s[seg] <= tb {
            let t0 = self.knots_s[seg];
            let pad = 4.0 * f64::EPSILON * (t0.abs() + ta.abs().max(tb.abs()));
            let lo = ta.max(t0) - t0 - pad;
            let hi = tb.min(self.knots_s[seg + 1]) - t0 + pad;
            let w = (hi - lo).max(0.0);
            for (j, c) in self.coeffs[seg * dof..(seg + 1) * dof].iter().enumerate() {
                let b = bernstein_abs_max_of_derivative::<ORDER>(c, lo, w);
                if b > out[j] {
                    out[j] = b;
                }
            }
            seg += 1;
        }
    }
}

/// Upper bound on |p⁽ʳ⁾| over τ ∈ [lo, lo + w] for p = Σ c_j τ^j and r = `ORDER`:
/// max_i |b_i| + 64 ε B_m, where b_i are the degree-m (m = 5 − r) Bernstein coefficients of
/// p⁽ʳ⁾ on the interval and B_i the same computed from absolute values (B_i is non-decreasing
/// in i, and B_m = Σ_j |d_j| (|lo| + w)^j bounds the absolute sums of every rounding error
/// involved).
#[inline]
fn bernstein_abs_max_of_derivative<const ORDER: usize>(c: &[f64; NC], lo: f64, w: f64) -> f64 {
    // Derivative coefficients d_j = (j+1)⋯(j+r) c_{j+r}, degree m; and their absolute values.
    let m = NC - 1 - ORDER;
    let mut d = [0.0; NC];
    let mut da = [0.0; NC];
    for j in 0..=m {
        d[j] = FALLING[ORDER][j] * c[j + ORDER];
        da[j] = d[j].abs();
    }
    // Taylor shift to lo (repeated synthetic division): coefficients of p⁽ʳ⁾(lo + s).
    let lo_abs = lo.abs();
    for i in 0..m {
        for k in (i..m).rev() {
            d[k] += lo * d[k + 1];
            da[k] += lo_abs * da[k + 1];
        }
    }
    // Scale s = w·u: coefficients in u ∈ [0, 1].
    let mut wp = 1.0;
    for k in 0..=m {
        d[k] *= wp;
        da[k] *= wp;
        wp *= w;
    }
    // Power → Bernstein (degree m): b_i = Σ_{k≤i} C(i,k)/C(m,k) a_k.
    let mut best: f64 = 0.0;
    let mut abs_sum: f64 = 0.0;
    for i in 0..=m {
        let (mut b, mut ba) = (0.0, 0.0);
        for k in 0..=i {
            let f = POWER_TO_BERNSTEIN[m][i][k];
            b += f * d[k];
            ba += f * da[k];
        }
        best = best.max(b.abs());
        abs_sum = abs_sum.max(ba);
    }
    best + 64.0 * f64::EPSILON * abs_sum
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("j{i}")).collect()
    }

    /// Value and first two derivatives of segment `seg`, joint `j` at local time tau.
    fn seg_eval(tr: &JointTrajectory, seg: usize, j: usize, tau: f64) -> [f64; 3] {
        let c = tr.coeffs[seg * tr.dof() + j];
        let mut r = [0.0; 3];
        for (p, &cp) in c.iter().enumerate() {
            let p_i = p as i32;
            r[0] += cp * tau.powi(p_i);
            if p >= 1 {
                r[1] += p as f64 * cp * tau.powi(p_i - 1);
            }
            if p >= 2 {
                r[2] += (p * (p - 1)) as f64 * cp * tau.powi(p_i - 2);
            }
        }
        r
    }

    #[test]
    fn natural_cubic_is_c2_at_interior_knots_and_natural_at_ends() {
        let t = [0.0, 0.3, 0.5, 1.2, 1.25, 2.0];
        let pos: Vec<Vec<f64>> = t.iter().map(|&x: &f64| vec![x.sin() * 3.0, x * x - 2.0 * x]).collect();
        let tr = JointTrajectory::natural_cubic(names(2), &t, &pos).unwrap();
        for k in 1..t.len() - 1 {
            for (j, &want) in pos[k].iter().enumerate() {
                let left = seg_eval(&tr, k - 1, j, t[k] - t[k - 1]);
                let right = seg_eval(&tr, k, j, 0.0);
                for d in 0..3 {
                    let scale = 1.0 + left[d].abs();
                    assert!(
                        (left[d] - right[d]).abs() < 1e-12 * scale,
                        "joint {j} knot {k} derivative {d}: {left:?} vs {right:?}"
                    );
                }
                assert!((right[0] - want).abs() < 1e-15 * (1.0 + want.abs()));
            }
        }
        for j in 0..tr.dof() {
            assert!(seg_eval(&tr, 0, j, 0.0)[2].abs() < 1e-12);
            assert!(seg_eval(&tr, t.len() - 2, j, t[t.len() - 1] - t[t.len() - 2])[2].abs() < 1e-12);
        }
    }

    #[test]
    fn clamped_cubic_is_c2_at_interior_knots() {
        let t = [0.0, 0.1, 0.4, 0.45, 1.0];
        let pos: Vec<Vec<f64>> = t.iter().map(|&x: &f64| vec![(3.0 * x).cos()]).collect();
        let tr = JointTrajectory::clamped_cubic(names(1), &t, &pos, &[0.7], &[-1.3]).unwrap();
        for k in 1..t.len() - 1 {
            let left = seg_eval(&tr, k - 1, 0, t[k] - t[k - 1]);
            let right = seg_eval(&tr, k, 0, 0.0);
            for d in 0..3 {
                assert!(
                    (left[d] - right[d]).abs() < 1e-11 * (1.0 + left[d].abs()),
                    "knot {k} derivative {d}"
                );
            }
        }
        assert!((seg_eval(&tr, 0, 0, 0.0)[1] - 0.7).abs() < 1e-13);
        assert!((seg_eval(&tr, 3, 0, 0.55)[1] + 1.3).abs() < 1e-12);
    }

    #[test]
    fn bernstein_bound_of_a_constant_derivative_is_exact_up_to_the_rounding_margin() {
        let c = [1.0, -2.0, 0.0, 0.0, 0.0, 0.0];
        let b = bernstein_abs_max_of_derivative::<1>(&c, 0.3, 0.2);
        assert!((2.0..2.0 * (1.0 + 1e-13)).contains(&b), "{b}");
    }

    #[test]
    fn bernstein_bound_of_the_second_derivative_of_a_quintic_is_exact_at_the_endpoint_maximum() {
        // p = τ⁵: p'' = 20 τ³ is increasing, so on [0.3, 0.5] its maximum is 20·0.5³ = 2.5, the
        // last Bernstein coefficient.
        let c = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let b = bernstein_abs_max_of_derivative::<2>(&c, 0.3, 0.2);
        assert!((2.5..2.5 * (1.0 + 1e-12)).contains(&b), "{b}");
    }

    #[test]
    fn velocity_bound_includes_the_piece_ending_at_ta() {
        // Piecewise linear with slopes 1 then 5: at the knot t = 1 both slopes count.
        let tr =
            JointTrajectory::piecewise_linear(names(1), &[0.0, 1.0, 2.0], &[vec![0.0], vec![1.0], vec![6.0]]).unwrap();
        let mut out = [0.0];
        tr.velocity_bound(0.5, 1.0, &mut out);
        assert!(out[0] >= 5.0, "{out:?}");
        tr.velocity_bound(0.2, 0.5, &mut out);
        assert!(out[0] < 1.0 + 1e-12, "{out:?}");
    }

    #[test]
    fn validation_rejects_bad_input() {
        let e = JointTrajectory::natural_cubic(names(1), &[0.0], &[vec![0.0]]).unwrap_err();
        assert_eq!(e, TrajectoryError::TooFewPoints(1));
        let e = JointTrajectory::natural_cubic(names(1), &[0.0, 0.0], &[vec![0.0], vec![1.0]]).unwrap_err();
        assert!(matches!(e, TrajectoryError::NonIncreasingTime { index: 1, .. }));
        let e = JointTrajectory::natural_cubic(names(1), &[0.0, f64::NAN], &[vec![0.0], vec![1.0]]).unwrap_err();
        assert!(matches!(e, TrajectoryError::NonFiniteTime { index: 1, .. }));
        let e = JointTrajectory::piecewise_linear(names(2), &[0.0, 1.0], &[vec![0.0, 1.0], vec![f64::INFINITY, 0.0]])
            .unwrap_err();
        assert!(matches!(e, TrajectoryError::NonFiniteValue { index: 1, ref joint, .. } if joint == "j0"));
        let e = JointTrajectory::piecewise_linear(names(2), &[0.0, 1.0], &[vec![0.0, 1.0], vec![0.0]]).unwrap_err();
        assert!(matches!(
            e,
            TrajectoryError::WrongLength {
                index: 1,
                expected: 2,
                got: 1,
                ..
            }
        ));
        let e = JointTrajectory::clamped_cubic(names(1), &[0.0, 1.0], &[vec![0.0], vec![1.0]], &[0.0], &[f64::NAN])
            .unwrap_err();
        assert!(matches!(e, TrajectoryError::NonFiniteValue { index: 1, .. }), "{e:?}");
        let e = JointTrajectory::natural_cubic(vec![], &[0.0, 1.0], &[vec![], vec![]]).unwrap_err();
        assert_eq!(e, TrajectoryError::NoJoints);
    }
}
