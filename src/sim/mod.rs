//! Closed-loop contact simulation of the compliant-motion controller (eq. 8) against a wall.
//!
//! The paper's simulation, generalised to any chain gaincert loads:
//! - [`dynamics`]: M(θ) by CRBA and C(θ, θ̇) by RNEA (Featherstone) for revolute/prismatic
//!   chains, allocation-free;
//! - [`environment`]: a compressive spring(-damper) wall with regularised Coulomb friction;
//! - [`controller`]: eq. (8) sampled with zero-order hold at period T, the force compensator
//!   Δx = H0/(τ_h s + 1) f discretised exactly (ZOH equivalent), Δθ = J⁺Δx with the
//!   compliance-weighted pseudo-inverse and Δθ̇ its exact time derivative;
//! - [`integrate`]: fixed-step RK4 (step h, T = N h) of plant, contact and sensor filter;
//! - [`verdict`]: the automatic stable/unstable classifier and its metrics;
//! - [`monodromy`]: the Jacobian of the one-period sampled map at a frozen steady-sliding state,
//!   its spectral radius, and the stability boundary in H0;
//!
//! Around them: the options and their checks (`options`), the validated parts of a run
//! ([`SimSetup`], `setup`), the integration-step check ([`step_estimate`]) and the runs
//! themselves (`run`). Entry points: [`simulate`] (one run) and [`sweep`] (H0 × k_e grid in
//! parallel).
//!
//! **Sign conventions.** f (in `Environment` and the plant) is the wall's force on the robot;
//! the joints feel τ_ext = J_cᵀ f. The force sensor and the compensator use the opposite, the
//! force the robot applies to the environment (a wrist sensor's reading), so that Δx = H0 f with
//! H0 > 0 moves the reference θ_d − Δθ away from the wall and reduces the contact force.

/// Calls `$body` with `$N` bound to the chain's dof as a constant (1..=MAX_JOINTS), so that the
/// hot recursions are compiled per size: loops unroll and bounds checks vanish. Sizes are
/// 0..=MAX_JOINTS by construction (a [`Chain`] has 1..=MAX_JOINTS joints, a task ≤ 6 rows); the
/// last arm serves MAX_JOINTS.
macro_rules! dispatch_n {
    ($n:expr, $N:ident => $body:expr) => {{
        match $n {
            0 => {
                const $N: usize = 0;
                $body
            }
            1 => {
                const $N: usize = 1;
                $body
            }
            2 => {
                const $N: usize = 2;
                $body
            }
            3 => {
                const $N: usize = 3;
                $body
            }
            4 => {
                const $N: usize = 4;
                $body
            }
            5 => {
                const $N: usize = 5;
                $body
            }
            6 => {
                const $N: usize = 6;
                $body
            }
            7 => {
                const $N: usize = 7;
                $body
            }
            8 => {
                const $N: usize = 8;
                $body
            }
            9 => {
                const $N: usize = 9;
                $body
            }
            10 => {
                const $N: usize = 10;
                $body
            }
            11 => {
                const $N: usize = 11;
                $body
            }
            12 => {
                const $N: usize = 12;
                $body
            }
            13 => {
                const $N: usize = 13;
                $body
            }
            14 => {
                const $N: usize = 14;
                $body
            }
            15 => {
                const $N: usize = 15;
                $body
            }
            _ => {
                const $N: usize = crate::model::MAX_JOINTS;
                $body
            }
        }
    }};
}

pub mod controller;
pub mod dense;
pub mod dynamics;
pub mod environment;
pub mod integrate;
pub mod lanes;
pub mod monodromy;
pub mod verdict;

mod options;
mod run;
mod series_csv;
mod setup;
mod step_estimate;

pub use controller::Compensator;
pub use environment::Environment;
pub use options::{JacobianAt, OptionError, SimOptions};
pub use run::{SimRun, SweepPoint, TimeSeries, force_reduction, free_motion, simulate, sweep};
pub use setup::SimSetup;
pub use step_estimate::{STEP_WARNING_THRESHOLD, StepEstimate, step_estimate};
pub use verdict::{Metrics, Verdict, VerdictOptions, VerdictReason, VerdictReport};

use thiserror::Error;

/// A commanded joint trajectory θ_d(t) with its first two derivatives.
///
/// Implemented by the trajectory module's joint splines (and by closed-form test paths).
pub trait Commanded: Sync {
    /// Number of joints.
    fn dof(&self) -> usize;
    /// Start time (s).
    fn t_start_s(&self) -> f64;
    /// End time (s).
    fn t_end_s(&self) -> f64;
    /// θ_d, θ̇_d, θ̈_d at `t` (slices of length `dof()`); outside [start, end] the trajectory
    /// holds its end values.
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]);
}

/// Problems assembling a simulation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// An option is invalid (`object` is `simulation`, `environment` or `compensator`).
    #[error("{object}.{}: {}", .error.field, .error.message)]
    Option {
        /// Which object.
        object: &'static str,
        /// The problem.
        error: OptionError,
    },
    /// Sizes of the parts do not match.
    #[error("{what}: expected {expected}, got {got}")]
    Dimension {
        /// What is mis-sized.
        what: String,
        /// Expected size.
        expected: usize,
        /// Actual size.
        got: usize,
    },
    /// The commanded trajectory's time span is empty or not finite.
    #[error("the commanded trajectory spans [{0}, {1}] s: expected finite times with end > start")]
    TimeSpan(f64, f64),
    /// The joint-space inertia is not positive definite at the start (massless chain?).
    #[error(
        "the joint-space inertia M(θ) is not positive definite at the commanded start (massless links without armature?)"
    )]
    SingularInertia,
    /// H0 is negative or not finite.
    #[error("H0 must be a finite number ≥ 0 m/N, got {0}")]
    InvalidH0(f64),
    /// The monodromy analysis failed.
    #[error("monodromy: {0}")]
    Monodromy(String),
}

impl SimError {
    /// Wraps an [`OptionError`] of `object` (for `map_err`).
    pub(crate) fn in_object(object: &'static str) -> impl FnOnce(OptionError) -> SimError {
        move |error| SimError::Option { object, error }
    }

    /// `Ok` if H0 is a finite number ≥ 0 (m/N), else [`SimError::InvalidH0`].
    pub(crate) fn check_h0(h0_m_per_n: f64) -> Result<(), SimError> {
        if h0_m_per_n.is_finite() && h0_m_per_n >= 0.0 {
            Ok(())
        } else {
            Err(SimError::InvalidH0(h0_m_per_n))
        }
    }
}
