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
//! - [`path_map`]: that analysis over every commanded-contact instant × wall stiffness values,
//!   and the frozen-time predicted boundary in H0 (a prediction, not a certificate);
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

#[macro_use]
mod dispatch;

pub mod controller;
pub mod dynamics;
pub mod environment;
pub mod integrate;
pub mod lanes;
pub mod lyapunov;
pub mod monodromy;
pub mod path_map;
pub mod verdict;

mod options;
mod run;
mod series_csv;
mod setup;
mod step_estimate;

pub use environment::{Environment, WallRanges};
pub use options::{JacobianAt, Record, RunLimits, SimOptions};
pub use run::{SimRun, Start, SweepPoint, TimeSeries, force_reduction, free_motion, simulate, simulate_with, sweep};
pub use setup::SimSetup;
pub use step_estimate::{STEP_WARNING_THRESHOLD, StepEstimate, step_estimate};
pub use verdict::{Metrics, RunVerdict, VerdictOptions, VerdictReason, VerdictReport};

use crate::input::checks::FieldError;
use thiserror::Error;

/// Problems assembling a simulation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// An option is invalid (`object` is `simulation`, `environment` or `compensator`).
    #[error("{object}.{}: {}", .error.field, .error.message)]
    Option {
        /// Which object.
        object: &'static str,
        /// The problem.
        error: FieldError,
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
    /// Wraps an [`FieldError`] of `object` (for `map_err`).
    pub(crate) fn in_object(object: &'static str) -> impl FnOnce(FieldError) -> SimError {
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
