//! The one interface to a commanded joint path: what the simulated controller follows
//! ([`CommandedPath`]) and, with knots and velocity bounds, what the certificate samples and
//! bounds ([`BoundedPath`]). [`JointTrajectory`] is the implementation every study uses; tests and
//! the frozen-time linearisation supply their own.

use super::JointTrajectory;

/// A commanded joint path θ_d(t) over [`t_start_s`, `t_end_s`].
///
/// [`t_start_s`]: CommandedPath::t_start_s
/// [`t_end_s`]: CommandedPath::t_end_s
pub trait CommandedPath: Sync {
    /// Number of joints.
    fn dof(&self) -> usize;
    /// First time (s).
    fn t_start_s(&self) -> f64;
    /// Last time (s).
    fn t_end_s(&self) -> f64;
    /// θ_d, θ̇_d, θ̈_d at `t` (slices of length `dof()`); outside [start, end] the path holds its
    /// end values.
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]);
}

/// A commanded path with what a guaranteed bound between samples needs: the knots and rigorous
/// velocity and acceleration bounds.
pub trait BoundedPath: CommandedPath {
    /// Times where the path's pieces join (s), including both ends; the certificate always
    /// samples them.
    fn knots_s(&self) -> &[f64];
    /// θ_d at `t` (length `dof()`).
    fn position(&self, t: f64, q: &mut [f64]);
    /// Rigorous upper bounds on sup |θ̇_d,k| over [ta, tb], per joint.
    fn velocity_bound(&self, ta: f64, tb: f64, out: &mut [f64]);
    /// Rigorous upper bounds on sup |θ̈_d,k| over [ta, tb], per joint.
    fn acceleration_bound(&self, ta: f64, tb: f64, out: &mut [f64]);
}

impl CommandedPath for JointTrajectory {
    fn dof(&self) -> usize {
        JointTrajectory::dof(self)
    }
    fn t_start_s(&self) -> f64 {
        JointTrajectory::t_start_s(self)
    }
    fn t_end_s(&self) -> f64 {
        JointTrajectory::t_end_s(self)
    }
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        JointTrajectory::eval(self, t, q, qd, qdd)
    }
}

impl BoundedPath for JointTrajectory {
    fn knots_s(&self) -> &[f64] {
        JointTrajectory::knots_s(self)
    }
    fn position(&self, t: f64, q: &mut [f64]) {
        JointTrajectory::position(self, t, q)
    }
    fn velocity_bound(&self, ta: f64, tb: f64, out: &mut [f64]) {
        JointTrajectory::velocity_bound(self, ta, tb, out)
    }
    fn acceleration_bound(&self, ta: f64, tb: f64, out: &mut [f64]) {
        JointTrajectory::acceleration_bound(self, ta, tb, out)
    }
}
