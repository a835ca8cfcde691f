//! gaincert: certifies the stability of robot compliant-motion gains.
//!
//! The sufficient small-gain condition of Kazerouni & Kim, *Stability of the Robot Compliant
//! Motion Control, Part II*: with the Cartesian sensitivity S(θ) = J Kp⁻¹ Jᵀ (eq. 14), a force
//! compensator Δx = H f keeps the contact loop stable if ‖H‖∞ < inf σmin(S) over the commanded
//! trajectory (eq. 19), equivalently ‖H‖∞ < 1 / sup σmax(V) with V = S⁻¹ = J⁻ᵀ Kp J⁻¹ (eq. 18;
//! the paper prints V = Jᵀ Kp J⁻¹ in eqs. 16–17, which is not the inverse of S).
#![warn(missing_docs)]

/// Sensitivity analysis: eqs. (14), (17)–(19) of Part II and guaranteed bounds over paths and sets.
pub mod analysis;
/// Batch trajectory audits: many trajectories, resumable and shardable.
pub mod audit;
/// The CI gate on proposed gain files.
pub mod check;
/// Command-line interface.
pub mod cli;
/// The sampled-data certificate validated against the simulator on a random corpus of studies.
pub mod corpus;
/// The input boundary: input errors, range checks, hashes of every file read.
pub mod input;
/// Forward kinematics and Jacobians.
pub mod kinematics;
/// Small dense linear algebra: Cholesky, LDLᵀ, symmetric eigenvalues.
pub mod linalg;
/// Robot models.
pub mod model;
/// Convex gain synthesis.
pub mod optimize;
/// The output layer: atomic files, CSV, JSON and JSON Lines.
pub mod output;
/// Reports: the certificate summary and the certificate report.
pub mod report;
/// Every default, with its unit.
pub mod settings;
/// Closed-loop contact simulation.
pub mod sim;
/// Study files: their DTOs, loading, and the immutable [`study::Scenario`] a command judges.
pub mod study;
/// Stability charts over a grid of one or two study parameters (`gaincert sweep`).
pub mod sweep;
/// Commanded trajectories: joint splines from Cartesian primitives, CSV and ROS files.
pub mod trajectory;
/// The certificate of a scenario and its closed-loop validation (analysis and simulation
/// orchestrated).
pub mod validation;
