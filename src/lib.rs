//! gaincert: certifies the stability of robot compliant-motion gains.
//!
//! The sufficient small-gain condition of Kazerouni & Kim, *Stability of the Robot Compliant
//! Motion Control, Part II*: with the Cartesian sensitivity S(θ) = J Kp⁻¹ Jᵀ (eq. 14), a force
//! compensator Δx = H f keeps the contact loop stable if ‖H‖∞ < inf σmin(S) over the commanded
//! trajectory (eq. 19), equivalently ‖H‖∞ < 1 / sup σmax(V) with V = S⁻¹ = J⁻ᵀ Kp J⁻¹ (eq. 18;
//! the paper prints V = Jᵀ Kp J⁻¹ in eqs. 16–17, which is not the inverse of S).
#![warn(missing_docs)]

/// Sensitivity analysis and certificates.
pub mod analysis;
/// Batch trajectory audits: many trajectories, resumable and shardable.
pub mod audit;
/// The CI gate on proposed gain files.
pub mod check;
/// Command-line interface.
pub mod cli;
/// Forward kinematics and Jacobians.
pub mod kinematics;
/// Robot models.
pub mod model;
/// Convex gain synthesis.
pub mod optimize;
/// The output layer: atomic files, CSV, JSON and JSON Lines.
pub mod output;
/// Reports: the certificate summary and the certificate report.
pub mod report;
/// Closed-loop contact simulation.
pub mod sim;
/// Study files and the input boundary.
pub mod spec;
/// Commanded trajectories: joint splines from Cartesian primitives, CSV and ROS files.
pub mod trajectory;
