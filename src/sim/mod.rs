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
//! Entry points: [`simulate`] (one run) and [`sweep`] (H0 × k_e grid in parallel).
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
mod series_csv;
pub mod verdict;

use controller::{Controller, Held, MAX_TASK};
use dense::{SquareBuf, cholesky_forward, cholesky_in_place};
use dynamics::{Frames, RigidBodyModel};
pub use environment::Environment;
use integrate::{ClosedLoop, LoopState, LoopWs, PeriodLog, Plant};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
pub use verdict::{Metrics, Verdict, VerdictOptions, VerdictReason, VerdictReport};

use crate::kinematics::TaskSpace;
use crate::model::{Chain, Gains, MAX_JOINTS};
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

/// Where the compensator's Jacobian J (and J̇) is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum JacobianAt {
    /// At the measured θ, θ̇ (the paper).
    #[default]
    Measured,
    /// At the commanded θ_d, θ̇_d.
    Desired,
}

/// Validated simulation options. Defaults of the optional ones are the paper as written
/// (see [`crate::settings`]); [`crate::study::simulation::SimulationDto`] is the file form.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SimOptions {
    /// Controller sample period T (s).
    pub controller_period_s: f64,
    /// RK4 step h (s); T must be an integer multiple of h.
    pub integration_step_s: f64,
    /// Gravity (world, m/s²); zero for a horizontal planar arm.
    pub gravity_world_m_per_s2: [f64; 3],
    /// Include −Kv Δθ̇ in eq. (8) (paper: yes).
    pub include_kv_dtheta_dot: bool,
    /// Include the J̇ part of Δθ̇ = d/dt (J⁺ Δx) (paper: yes, the exact derivative).
    pub include_jdot_term: bool,
    /// Where J⁺ is evaluated (paper: measured θ).
    pub jacobian_at: JacobianAt,
    /// Cut-off of the force sensor's first-order low-pass (Hz), integrated with the plant and
    /// sampled by the controller; `None` = the controller samples the contact force directly.
    pub sensor_lowpass_hz: Option<f64>,
    /// Computation delay: τ_k is applied at t_k + delay (s), 0 ≤ delay ≤ T, a multiple of h
    /// (paper: 0, torque applied at the sample instant).
    pub torque_delay_s: f64,
    /// Fraction α ∈ [0, 1] of Kv acting continuously (an analog velocity loop on the held
    /// reference θ̇_d − Δθ̇) instead of through the sampled controller (paper: 0).
    pub kv_continuous_fraction: f64,
    /// M̂ = factor · M in the feedforward (paper: 1).
    pub model_mismatch_m: f64,
    /// Ĉ = factor · C in the feedforward (paper: 1).
    pub model_mismatch_c: f64,
    /// Classifier thresholds.
    pub verdict: VerdictOptions,
}

/// An invalid option, naming the field (relative to its object) and what is expected.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field}: {message}")]
pub struct OptionError {
    /// Field name, e.g. `controller_period_s`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

fn opt_err(field: &str, message: impl Into<String>) -> OptionError {
    OptionError {
        field: field.into(),
        message: message.into(),
    }
}

fn check_pos(field: &str, v: f64) -> Result<(), OptionError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(opt_err(field, format!("expected a finite number > 0, got {v}")))
    }
}

fn check_nonneg(field: &str, v: f64) -> Result<(), OptionError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(opt_err(field, format!("expected a finite number ≥ 0, got {v}")))
    }
}

/// `a / b` as an integer if it is one to 1e-9 relative.
fn integer_ratio(a: f64, b: f64) -> Option<usize> {
    let r = a / b;
    let k = r.round();
    ((r - k).abs() <= 1e-9 * r.max(1.0) && k >= 0.0).then_some(k as usize)
}

impl SimOptions {
    /// The paper's options (issue item 7) for a given T, h and gravity.
    pub fn paper(controller_period_s: f64, integration_step_s: f64, gravity_world_m_per_s2: [f64; 3]) -> Self {
        Self {
            controller_period_s,
            integration_step_s,
            gravity_world_m_per_s2,
            include_kv_dtheta_dot: true,
            include_jdot_term: true,
            jacobian_at: JacobianAt::Measured,
            sensor_lowpass_hz: Some(crate::settings::PAPER_SENSOR_LOWPASS_HZ),
            torque_delay_s: 0.0,
            kv_continuous_fraction: 0.0,
            model_mismatch_m: 1.0,
            model_mismatch_c: 1.0,
            verdict: VerdictOptions::default(),
        }
    }

    /// Checks every option; the error names the field.
    pub fn validate(&self) -> Result<(), OptionError> {
        check_pos("controller_period_s", self.controller_period_s)?;
        check_pos("integration_step_s", self.integration_step_s)?;
        if self.integration_step_s > self.controller_period_s {
            return Err(opt_err(
                "integration_step_s",
                format!(
                    "the integration step {} s exceeds the controller period {} s",
                    self.integration_step_s, self.controller_period_s
                ),
            ));
        }
        if integer_ratio(self.controller_period_s, self.integration_step_s).is_none() {
            return Err(opt_err(
                "controller_period_s",
                format!(
                    "the controller period {} s must be an integer multiple of the integration step {} s (ratio {})",
                    self.controller_period_s,
                    self.integration_step_s,
                    self.controller_period_s / self.integration_step_s
                ),
            ));
        }
        if !self.gravity_world_m_per_s2.iter().all(|g| g.is_finite()) {
            return Err(opt_err("gravity_world_m_per_s2", "expected finite numbers"));
        }
        if let Some(fc) = self.sensor_lowpass_hz {
            check_pos("sensor_lowpass_hz", fc)?;
        }
        check_nonneg("torque_delay_s", self.torque_delay_s)?;
        if self.torque_delay_s > self.controller_period_s * (1.0 + 1e-12) {
            return Err(opt_err(
                "torque_delay_s",
                "the computation delay cannot exceed the controller period",
            ));
        }
        if integer_ratio(self.torque_delay_s, self.integration_step_s).is_none() {
            return Err(opt_err(
                "torque_delay_s",
                "the computation delay must be an integer multiple of the integration step",
            ));
        }
        if !(self.kv_continuous_fraction.is_finite() && (0.0..=1.0).contains(&self.kv_continuous_fraction)) {
            return Err(opt_err(
                "kv_continuous_fraction",
                format!("expected a number in [0, 1], got {}", self.kv_continuous_fraction),
            ));
        }
        check_nonneg("model_mismatch_m", self.model_mismatch_m)?;
        check_nonneg("model_mismatch_c", self.model_mismatch_c)?;
        let v = &self.verdict;
        if let Some(t) = v.impact_transient_s {
            check_nonneg("verdict.impact_transient_s", t)?;
        }
        check_nonneg("verdict.end_margin_s", v.end_margin_s)?;
        if !(v.steady_penetration_fraction.is_finite() && (0.0..=1.0).contains(&v.steady_penetration_fraction)) {
            return Err(opt_err(
                "verdict.steady_penetration_fraction",
                "expected a number in [0, 1]",
            ));
        }
        check_pos("verdict.detrend_window_s", v.detrend_window_s)?;
        check_nonneg("verdict.oscillation_floor_fraction", v.oscillation_floor_fraction)?;
        check_pos("verdict.growth_ratio_threshold", v.growth_ratio_threshold)?;
        check_pos("verdict.divergence_joint_error_rad", v.divergence_joint_error_rad)?;
        check_pos("verdict.divergence_penetration_m", v.divergence_penetration_m)?;
        Ok(())
    }

    /// RK4 steps per controller period (valid options).
    pub fn substeps(&self) -> usize {
        integer_ratio(self.controller_period_s, self.integration_step_s)
            .unwrap_or(1)
            .max(1)
    }

    /// RK4 steps of computation delay (valid options).
    pub fn delay_steps(&self) -> usize {
        integer_ratio(self.torque_delay_s, self.integration_step_s).unwrap_or(0)
    }
}

impl Environment {
    /// Checks the wall parameters; the error names the field.
    pub fn validate(&self) -> Result<(), OptionError> {
        if !self.point_world_m.iter().all(|v| v.is_finite()) {
            return Err(opt_err("wall.point_world_m", "expected finite numbers"));
        }
        let nn = self.normal_world.norm();
        if !nn.is_finite() || (nn - 1.0).abs() > 1e-9 {
            return Err(opt_err(
                "wall.normal_world",
                format!("expected a unit vector, norm is {nn}"),
            ));
        }
        check_pos("stiffness_n_per_m", self.stiffness_n_per_m)?;
        check_nonneg("damping_n_s_per_m", self.damping_n_s_per_m)?;
        check_nonneg("friction_coefficient", self.friction_coefficient)?;
        check_pos("friction_velocity_scale_m_per_s", self.friction_velocity_scale_m_per_s)?;
        check_nonneg("contact_radius_m", self.contact_radius_m)?;
        let vs = self.surface_velocity_world_m_per_s;
        if !vs.iter().all(|v| v.is_finite()) || vs.dot(&self.normal_world).abs() > 1e-12 * (1.0 + vs.norm()) {
            return Err(opt_err(
                "surface_velocity_world_m_per_s",
                "expected a finite velocity tangent to the wall",
            ));
        }
        Ok(())
    }
}

/// The force compensator H(s) = H0/(τ_h s + 1) along unit task directions. H0 is per run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Compensator {
    /// τ_h (s), > 0.
    pub time_constant_s: f64,
    /// Orthonormal task-frame directions (each of the task dimension).
    pub directions_task: Vec<Vec<f64>>,
}

impl Compensator {
    /// Validates τ_h > 0 and at least one finite non-zero direction; directions are normalised
    /// and must be mutually orthogonal. Field names: `time_constant_s`, `directions[i]`.
    pub fn new(time_constant_s: f64, directions_task: Vec<Vec<f64>>) -> Result<Self, OptionError> {
        check_pos("time_constant_s", time_constant_s)?;
        if directions_task.is_empty() {
            return Err(opt_err("directions", "at least one compensator direction is needed"));
        }
        let mut dirs = Vec::with_capacity(directions_task.len());
        for (i, d) in directions_task.into_iter().enumerate() {
            let f = format!("directions[{i}]");
            let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
            if d.is_empty() || !norm.is_finite() || norm < 1e-12 {
                return Err(opt_err(&f, "expected a finite, non-zero vector"));
            }
            let d: Vec<f64> = d.iter().map(|x| x / norm).collect();
            for (j, o) in dirs.iter().enumerate() {
                let o: &Vec<f64> = o;
                if o.len() != d.len() {
                    return Err(opt_err(
                        &f,
                        format!("has {} components, directions[{j}] has {}", d.len(), o.len()),
                    ));
                }
                let dot: f64 = o.iter().zip(&d).map(|(a, b)| a * b).sum();
                if dot.abs() > 1e-9 {
                    return Err(opt_err(
                        &f,
                        format!("is not orthogonal to directions[{j}] (cos = {dot:.3e})"),
                    ));
                }
            }
            dirs.push(d);
        }
        Ok(Self {
            time_constant_s,
            directions_task: dirs,
        })
    }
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

/// Everything one simulation needs. Build with [`SimSetup::new`]; `Sync`, shared by sweeps.
pub struct SimSetup<'a> {
    chain: &'a Chain,
    gains: &'a Gains,
    task: TaskSpace,
    commanded: &'a dyn Commanded,
    environment: Environment,
    compensator: Compensator,
    options: SimOptions,
    model: RigidBodyModel,
    /// The path part of the step estimate on `environment`.
    path_inertia: PathInertia,
}

impl<'a> SimSetup<'a> {
    /// Validates and assembles a simulation.
    pub fn new(
        chain: &'a Chain,
        gains: &'a Gains,
        task: TaskSpace,
        commanded: &'a dyn Commanded,
        environment: Environment,
        compensator: Compensator,
        options: SimOptions,
    ) -> Result<Self, SimError> {
        let n = chain.dof();
        let dim = |what: &str, expected, got| {
            if expected == got {
                Ok(())
            } else {
                Err(SimError::Dimension {
                    what: what.into(),
                    expected,
                    got,
                })
            }
        };
        dim("commanded trajectory joints", n, commanded.dof())?;
        dim("kp gains", n, gains.kp_nm_per_rad.len())?;
        dim("kv gains", n, gains.kv_nm_s_per_rad.len())?;
        if gains
            .kp_nm_per_rad
            .iter()
            .chain(&gains.kv_nm_s_per_rad)
            .any(|g| !(g.is_finite() && *g > 0.0))
        {
            return Err(SimError::Option {
                object: "gains",
                error: opt_err("kp/kv", "gains must be finite and > 0"),
            });
        }
        let m = task.dim();
        for (i, d) in compensator.directions_task.iter().enumerate() {
            dim(
                &format!("compensator.directions[{i}] components (task `{}`)", task.name()),
                m,
                d.len(),
            )?;
        }
        if let TaskSpace::Full {
            characteristic_length_m: l,
        } = task
            && !(l.is_finite() && l > 0.0)
        {
            return Err(SimError::Option {
                object: "task",
                error: opt_err("characteristic_length_m", "expected > 0"),
            });
        }
        options.validate().map_err(|error| SimError::Option {
            object: "simulation",
            error,
        })?;
        environment.validate().map_err(|error| SimError::Option {
            object: "environment",
            error,
        })?;
        check_pos("time_constant_s", compensator.time_constant_s).map_err(|error| SimError::Option {
            object: "compensator",
            error,
        })?;
        let (t0, t1) = (commanded.t_start_s(), commanded.t_end_s());
        if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
            return Err(SimError::TimeSpan(t0, t1));
        }
        let model = RigidBodyModel::new(chain, Vector3::from(options.gravity_world_m_per_s2));
        let (mut q, mut qd, mut qdd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        commanded.eval(t0, &mut q[..n], &mut qd[..n], &mut qdd[..n]);
        let mut fr = Frames::new();
        let mut mm = SquareBuf::zeros(n);
        model.mass_matrix(&q[..n], &mut fr, &mut mm);
        cholesky_in_place(&mut mm).map_err(|_| SimError::SingularInertia)?;
        let periods = periods_of(&options, t0, t1);
        let path_inertia = PathInertia::along(&model, commanded, periods, options.controller_period_s, &environment);
        Ok(Self {
            chain,
            gains,
            task,
            commanded,
            environment,
            compensator,
            options,
            model,
            path_inertia,
        })
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        self.chain
    }
    /// The gains.
    pub fn gains(&self) -> &Gains {
        self.gains
    }
    /// The task space.
    pub fn task(&self) -> TaskSpace {
        self.task
    }
    /// The commanded trajectory.
    pub fn commanded(&self) -> &dyn Commanded {
        self.commanded
    }
    /// The environment.
    pub fn environment(&self) -> &Environment {
        &self.environment
    }
    /// The compensator.
    pub fn compensator(&self) -> &Compensator {
        &self.compensator
    }
    /// The options.
    pub fn options(&self) -> &SimOptions {
        &self.options
    }
    /// The dynamics model.
    pub fn model(&self) -> &RigidBodyModel {
        &self.model
    }

    /// Number of controller periods of a run: ⌊(t_end − t_start)/T⌋.
    pub fn periods(&self) -> usize {
        periods_of(&self.options, self.commanded.t_start_s(), self.commanded.t_end_s())
    }

    /// The closed loop for an environment and H0.
    pub(crate) fn closed_loop<'s>(&'s self, env: &Environment, h0: f64) -> ClosedLoop<'s> {
        let n = self.chain.dof();
        let m = self.task.dim();
        let o = &self.options;
        let alpha = o.kv_continuous_fraction;
        let mut kp = [0.0; MAX_JOINTS];
        let mut kv_s = [0.0; MAX_JOINTS];
        let mut kv_c = [0.0; MAX_JOINTS];
        let mut w = [0.0; MAX_JOINTS];
        for i in 0..n {
            kp[i] = self.gains.kp_nm_per_rad[i];
            w[i] = 1.0 / kp[i];
            kv_s[i] = (1.0 - alpha) * self.gains.kv_nm_s_per_rad[i];
            kv_c[i] = alpha * self.gains.kv_nm_s_per_rad[i];
        }
        let mut dirs = [[0.0; MAX_TASK]; MAX_TASK];
        let n_dirs = self.compensator.directions_task.len().min(MAX_TASK);
        for (j, d) in self.compensator.directions_task.iter().take(MAX_TASK).enumerate() {
            dirs[j][..m].copy_from_slice(&d[..m]);
        }
        let tau_h = self.compensator.time_constant_s;
        ClosedLoop {
            plant: Plant {
                model: &self.model,
                wall: env.lanes(),
                task: self.task,
                n,
                m,
                sensor_rate_per_s: o.sensor_lowpass_hz.map(|f| 2.0 * std::f64::consts::PI * f),
                kv_cont: kv_c,
                has_cont: alpha > 0.0,
            },
            ctrl: Controller {
                chain: self.chain,
                model: &self.model,
                task: self.task,
                n,
                m,
                kp,
                kv_sampled: kv_s,
                w,
                dirs,
                n_dirs,
                h0,
                tau_h,
                decay: (-o.controller_period_s / tau_h).exp(),
                include_kv_dtheta_dot: o.include_kv_dtheta_dot,
                include_jdot_term: o.include_jdot_term,
                jacobian_at: o.jacobian_at,
                mismatch_m: o.model_mismatch_m,
                mismatch_c: o.model_mismatch_c,
            },
            h: o.integration_step_s,
            substeps: o.substeps(),
            delay_steps: o.delay_steps(),
        }
    }
}

/// Time series of a run, sampled at every controller instant t_k (index k), stored as flat
/// row-major arrays (sample k of a per-joint channel is `[k*n .. (k+1)*n]`). Per-period entries
/// (`normal_force_max_n`, `contact_losses`) describe [t_k, t_{k+1}) and are 0 at the last sample.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct TimeSeries {
    /// Joints n.
    pub dof: usize,
    /// Task dimension m (width of `delta_x_task_m`).
    pub task_dim: usize,
    /// Sample times (s).
    pub t_s: Vec<f64>,
    /// Measured θ (rad or m), n per sample.
    pub q: Vec<f64>,
    /// Measured θ̇ (rad/s or m/s), n per sample.
    pub qd: Vec<f64>,
    /// Commanded θ_d, n per sample.
    pub q_desired: Vec<f64>,
    /// Tip position (world, m), 3 per sample.
    pub tip_world_m: Vec<f64>,
    /// Normal contact force f_n (N).
    pub normal_force_n: Vec<f64>,
    /// Magnitude of the friction force (N).
    pub tangential_force_n: Vec<f64>,
    /// Largest f_n over the period at integration-step resolution (N).
    pub normal_force_max_n: Vec<f64>,
    /// Contact losses in the period at integration-step resolution.
    pub contact_losses: Vec<u32>,
    /// Compensator output Δx (task coordinates, m), m per sample.
    pub delta_x_task_m: Vec<f64>,
    /// Torque τ_k of the sampled controller (N·m or N), n per sample.
    pub tau: Vec<f64>,
    /// Penetration of the commanded tip position (m).
    pub commanded_penetration_m: Vec<f64>,
}

impl TimeSeries {
    fn with_capacity(n: usize, m: usize, len: usize) -> Self {
        Self {
            dof: n,
            task_dim: m,
            t_s: Vec::with_capacity(len),
            q: Vec::with_capacity(len * n),
            qd: Vec::with_capacity(len * n),
            q_desired: Vec::with_capacity(len * n),
            tip_world_m: Vec::with_capacity(len * 3),
            normal_force_n: Vec::with_capacity(len),
            tangential_force_n: Vec::with_capacity(len),
            normal_force_max_n: Vec::with_capacity(len),
            contact_losses: Vec::with_capacity(len),
            delta_x_task_m: Vec::with_capacity(len * m),
            tau: Vec::with_capacity(len * n),
            commanded_penetration_m: Vec::with_capacity(len),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// θ at sample k.
    pub fn q_at(&self, k: usize) -> &[f64] {
        &self.q[k * self.dof..(k + 1) * self.dof]
    }
}

/// One simulation run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimRun {
    /// H0 of the run (m/N).
    pub h0_m_per_n: f64,
    /// The environment used.
    pub environment: Environment,
    /// The options used.
    pub options: SimOptions,
    /// The time series.
    pub series: TimeSeries,
    /// Verdict and metrics.
    pub report: VerdictReport,
    /// Warnings (integration step, setup).
    pub warnings: Vec<String>,
}

impl SimRun {
    /// The verdict.
    pub fn verdict(&self) -> Verdict {
        self.report.verdict
    }
    /// The metrics.
    pub fn metrics(&self) -> &Metrics {
        &self.report.metrics
    }
}

/// Relative force reduction 1 − f̄_run / f̄_baseline of a run against a baseline (normally
/// H0 = 0), both means taken over the baseline's steady window. `None` if the baseline has no
/// steady window or zero mean force.
pub fn force_reduction(baseline: &SimRun, run: &SimRun) -> Option<f64> {
    let w = baseline.metrics().steady_window_s?;
    let fb = baseline.metrics().mean_steady_normal_force_n?;
    let fr = verdict::mean_over(&run.series.t_s, &run.series.normal_force_n, w)?;
    (fb != 0.0).then(|| 1.0 - fr / fb)
}

/// Step-size estimates from the commanded path (evaluated at every controller sample):
/// λ_n = nᵀ J_c M⁻¹ J_cᵀ n, the inverse effective mass of the contact point along the wall
/// normal, and λ_max(J_c M⁻¹ J_cᵀ), an upper bound of its inverse mass in any direction.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepEstimate {
    /// max λ_n over the path (1/kg).
    pub max_inverse_mass_normal_per_kg: f64,
    /// max λ_max over the path (1/kg).
    pub max_inverse_mass_per_kg: f64,
    /// ω_max = max(√(k_e λ_n), b λ_n): the stiffest contact mode (rad/s).
    pub omega_max_rad_per_s: f64,
    /// Largest commanded penetration (m).
    pub max_commanded_penetration_m: f64,
}

/// The wall-geometry part of a [`StepEstimate`]: the path's inverse masses at the contact
/// point and its largest commanded penetration. It does not depend on the wall's stiffness or
/// damping, so a setup computes it once for its own wall and every run and sweep point on that
/// wall reuses it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PathInertia {
    max_inverse_mass_normal_per_kg: f64,
    max_inverse_mass_per_kg: f64,
    max_commanded_penetration_m: f64,
}

impl PathInertia {
    /// Evaluates the commanded path at its start and every `period_s` after it, `periods` + 1
    /// samples.
    fn along(model: &RigidBodyModel, cmd: &dyn Commanded, periods: usize, period_s: f64, env: &Environment) -> Self {
        let n = model.dof();
        let (mut q, mut qd, mut qdd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        let mut fr = Frames::new();
        let mut mm = SquareBuf::zeros(n);
        let mut est = PathInertia {
            max_inverse_mass_normal_per_kg: 0.0,
            max_inverse_mass_per_kg: 0.0,
            max_commanded_penetration_m: f64::NEG_INFINITY,
        };
        let t0 = cmd.t_start_s();
        for k in 0..=periods {
            cmd.eval(t0 + k as f64 * period_s, &mut q[..n], &mut qd[..n], &mut qdd[..n]);
            model.mass_matrix(&q[..n], &mut fr, &mut mm);
            if cholesky_in_place(&mut mm).is_err() {
                continue;
            }
            let tip = fr.tip_m();
            let xc = env.contact_point_m(&tip);
            // Columns of L⁻¹ J_cᵀ for the world axes: Λ = J_c M⁻¹ J_cᵀ = (L⁻¹J_cᵀ)ᵀ(L⁻¹J_cᵀ).
            let mut cols = [[0.0; MAX_JOINTS]; 3];
            for (a, col) in cols.iter_mut().enumerate() {
                for (i, c) in col.iter_mut().enumerate().take(n) {
                    *c = fr.point_jacobian_column(i, &xc)[a];
                }
                cholesky_forward(&mm, col);
            }
            let mut lam = Matrix3::zeros();
            for a in 0..3 {
                for b in 0..3 {
                    lam[(a, b)] = (0..n).map(|i| cols[a][i] * cols[b][i]).sum::<f64>();
                }
            }
            let nrm = env.normal_world;
            let ln = (nrm.transpose() * lam * nrm)[0];
            let lmax = lam.symmetric_eigenvalues().max();
            est.max_inverse_mass_normal_per_kg = est.max_inverse_mass_normal_per_kg.max(ln);
            est.max_inverse_mass_per_kg = est.max_inverse_mass_per_kg.max(lmax);
            est.max_commanded_penetration_m = est.max_commanded_penetration_m.max(env.penetration_m(&tip));
        }
        est
    }
}

/// Whole controller periods in the commanded span [t0_s, t1_s].
fn periods_of(options: &SimOptions, t0_s: f64, t1_s: f64) -> usize {
    ((t1_s - t0_s) / options.controller_period_s + 1e-9).floor() as usize
}

/// The walls `a` and `b` have the same geometry (point, normal, contact radius): the same
/// [`PathInertia`].
fn same_wall_geometry(a: &Environment, b: &Environment) -> bool {
    a.point_world_m == b.point_world_m && a.normal_world == b.normal_world && a.contact_radius_m == b.contact_radius_m
}

/// Computes the [`StepEstimate`] of a setup for an environment (the path part is the setup's
/// own when `env` has the geometry of the setup's wall, as in a k_e sweep).
pub fn step_estimate(setup: &SimSetup, env: &Environment) -> StepEstimate {
    let p = if same_wall_geometry(env, &setup.environment) {
        setup.path_inertia
    } else {
        PathInertia::along(
            &setup.model,
            setup.commanded,
            setup.periods(),
            setup.options.controller_period_s,
            env,
        )
    };
    let ln = p.max_inverse_mass_normal_per_kg;
    StepEstimate {
        max_inverse_mass_normal_per_kg: ln,
        max_inverse_mass_per_kg: p.max_inverse_mass_per_kg,
        omega_max_rad_per_s: (env.stiffness_n_per_m * ln).sqrt().max(env.damping_n_s_per_m * ln),
        max_commanded_penetration_m: p.max_commanded_penetration_m,
    }
}

/// Threshold on h·ω above which RK4's accuracy on the mode is doubtful (its stability limit on
/// the imaginary axis is 2.83; at 0.5 the per-step amplitude error is ≈ 0.5⁶/144 ≈ 1e-4).
pub const STEP_WARNING_THRESHOLD: f64 = 0.5;

/// Simulates the closed loop with compensator gain `h0_m_per_n` (m/N) over the commanded
/// trajectory, from the commanded state at its start, and classifies the run.
///
/// An invalid H0 (negative or not finite) gives a run with no samples and a divergent verdict
/// naming the problem; validate H0 at the input boundary.
pub fn simulate(setup: &SimSetup, h0_m_per_n: f64) -> SimRun {
    simulate_in(setup, &setup.environment, h0_m_per_n)
}

fn simulate_in(setup: &SimSetup, env: &Environment, h0: f64) -> SimRun {
    let n = setup.chain.dof();
    let m = setup.task.dim();
    let o = &setup.options;
    let periods = setup.periods();
    let mut series = TimeSeries::with_capacity(n, m, periods + 1);
    let mut warnings = Vec::new();
    let transient = o.verdict.transient_s(setup.compensator.time_constant_s);
    if !(h0.is_finite() && h0 >= 0.0) {
        let msg = SimError::InvalidH0(h0).to_string();
        let rec = verdict::ForceRecord {
            t_s: &[],
            normal_force_n: &[],
            normal_force_max_n: &[],
            contact_losses: &[],
            commanded_penetration_m: &[],
            first_contact_s: None,
            max_joint_error_rad: 0.0,
            max_penetration_m: 0.0,
            fault: Some(&msg),
        };
        let report = verdict::classify(&rec, &o.verdict, transient);
        return SimRun {
            h0_m_per_n: h0,
            environment: *env,
            options: *o,
            series,
            report,
            warnings: vec![msg],
        };
    }
    let est = step_estimate(setup, env);
    let h = o.integration_step_s;
    if h * est.omega_max_rad_per_s > STEP_WARNING_THRESHOLD {
        warnings.push(format!(
            "integration step h = {h} s is large for the stiffest contact mode: h·ω_max = {:.3} > {STEP_WARNING_THRESHOLD} \
             (ω_max = {:.1} rad/s from k_e and the contact point's effective mass along the normal)",
            h * est.omega_max_rad_per_s,
            est.omega_max_rad_per_s
        ));
    }
    if let Some(fc) = o.sensor_lowpass_hz {
        let wc = 2.0 * std::f64::consts::PI * fc;
        if h * wc > STEP_WARNING_THRESHOLD {
            warnings.push(format!(
                "integration step h = {h} s is large for the {fc} Hz sensor filter: h·ω_c = {:.3}",
                h * wc
            ));
        }
    }
    if est.max_commanded_penetration_m <= 0.0 {
        warnings.push("the commanded tip path never penetrates the wall: the run cannot test the contact loop".into());
    }

    let lp = setup.closed_loop(env, h0);
    let cmd = setup.commanded;
    let t0 = cmd.t_start_s();
    let period = o.controller_period_s;
    let mut st = LoopState {
        x: [0.0; integrate::MAX_STATE],
        xh: [0.0; MAX_TASK],
        held_prev: Held::zero(),
    };
    {
        let (mut q, mut qd, mut qdd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        cmd.eval(t0, &mut q[..n], &mut qd[..n], &mut qdd[..n]);
        st.x[..n].copy_from_slice(&q[..n]);
        st.x[n..2 * n].copy_from_slice(&qd[..n]);
    }
    let mut ws = LoopWs::new();
    let mut log = PeriodLog::default();
    let mut fault: Option<String> = None;
    let mut max_err = 0.0f64;
    let bound_err = o.verdict.divergence_joint_error_rad;
    let bound_pen = o.verdict.divergence_penetration_m;
    for k in 0..=periods {
        let t_k = t0 + k as f64 * period;
        let out = lp.control(&mut ws, cmd, t_k, &mut st);
        if k == 0 {
            st.held_prev = out.held;
        }
        let cmd_pen = env.penetration_m(&ws.ctrl.fr.tip_m());
        series.t_s.push(t_k);
        series.q.extend_from_slice(&st.x[..n]);
        series.qd.extend_from_slice(&st.x[n..2 * n]);
        series.q_desired.extend_from_slice(&out.q_des[..n]);
        series.delta_x_task_m.extend_from_slice(&out.delta_x[..m]);
        series.tau.extend_from_slice(&out.held.tau[..n]);
        series.commanded_penetration_m.push(cmd_pen);
        for i in 0..n {
            max_err = max_err.max((st.x[i] - out.q_des[i]).abs());
        }
        let finite =
            st.x[..lp.plant.nx()].iter().all(|v| v.is_finite()) && out.held.tau[..n].iter().all(|v| v.is_finite());
        if out.singular && fault.is_none() {
            fault = Some(format!(
                "J W Jᵀ is singular at t = {t_k:.4} s: the compensation cannot be mapped to the joints"
            ));
        }
        let stop = !finite || fault.is_some() || max_err > bound_err || log.max_penetration_m > bound_pen;
        let info = if k < periods && !stop {
            let info = lp.integrate_period(&mut ws, t_k, &mut st, &out, &mut log);
            series.normal_force_max_n.push(log.normal_max_n.max(info.normal_n));
            series.contact_losses.push(log.losses);
            info
        } else {
            let info = lp.plant.contact_at(&mut ws.plant, &st.x);
            series.normal_force_max_n.push(info.normal_n);
            series.contact_losses.push(0);
            info
        };
        series.tip_world_m.extend_from_slice(info.tip_m.as_slice());
        series.normal_force_n.push(info.normal_n);
        series.tangential_force_n.push(info.tangential_world_n.norm());
        if !finite && fault.is_none() {
            fault = Some(format!("non-finite state at t = {t_k:.4} s"));
        }
        if log.singular_inertia && fault.is_none() {
            fault = Some("the joint-space inertia became singular".into());
        }
        if stop {
            break;
        }
    }
    // Friction stiffness: the regularised law is viscous with up to μ f_n / v_s at low slip.
    let rate = log.max_friction_viscosity * est.max_inverse_mass_per_kg;
    if h * rate > STEP_WARNING_THRESHOLD {
        warnings.push(format!(
            "integration step h = {h} s is large for the friction regularisation: h·μ f_n/(v_s m_eff) reached {:.3}",
            h * rate
        ));
    }
    let rec = verdict::ForceRecord {
        t_s: &series.t_s,
        normal_force_n: &series.normal_force_n,
        normal_force_max_n: &series.normal_force_max_n,
        contact_losses: &series.contact_losses,
        commanded_penetration_m: &series.commanded_penetration_m,
        first_contact_s: log.first_contact_s,
        max_joint_error_rad: max_err,
        max_penetration_m: log.max_penetration_m,
        fault: fault.as_deref(),
    };
    let report = verdict::classify(&rec, &o.verdict, transient);
    SimRun {
        h0_m_per_n: h0,
        environment: *env,
        options: *o,
        series,
        report,
        warnings,
    }
}

/// One point of a sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepPoint {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// Wall stiffness k_e (N/m).
    pub stiffness_n_per_m: f64,
    /// Verdict and metrics.
    pub report: VerdictReport,
    /// Warnings of the run.
    pub warnings: Vec<String>,
}

/// Runs every (k_e, H0) pair in parallel (rayon); results in the order k_e-major, H0-minor,
/// identical for any thread count (each run is sequential and independent).
pub fn sweep(setup: &SimSetup, h0s_m_per_n: &[f64], stiffnesses_n_per_m: &[f64]) -> Result<Vec<SweepPoint>, SimError> {
    for &h0 in h0s_m_per_n {
        if !(h0.is_finite() && h0 >= 0.0) {
            return Err(SimError::InvalidH0(h0));
        }
    }
    for &k in stiffnesses_n_per_m {
        check_pos("stiffness_n_per_m", k).map_err(|error| SimError::Option {
            object: "environment",
            error,
        })?;
    }
    let grid: Vec<(f64, f64)> = stiffnesses_n_per_m
        .iter()
        .flat_map(|&k| h0s_m_per_n.iter().map(move |&h| (k, h)))
        .collect();
    Ok(grid
        .par_iter()
        .map(|&(k, h0)| {
            let mut env = setup.environment;
            env.stiffness_n_per_m = k;
            let run = simulate_in(setup, &env, h0);
            SweepPoint {
                h0_m_per_n: h0,
                stiffness_n_per_m: k,
                report: run.report,
                warnings: run.warnings,
            }
        })
        .collect())
}

/// Runs a torque-free, contact-free motion of the chain alone from (θ0, θ̇0) with the same RK4
/// and dynamics as [`simulate`] (for energy-conservation checks); returns (θ, θ̇) after
/// `steps` steps of `h` seconds.
pub fn free_motion(model: &RigidBodyModel, q0: &[f64], qd0: &[f64], h: f64, steps: usize) -> (Vec<f64>, Vec<f64>) {
    let n = model.dof();
    let plant = Plant::free(model);
    let mut x = [0.0; integrate::MAX_STATE];
    x[..n].copy_from_slice(q0);
    x[n..2 * n].copy_from_slice(qd0);
    let mut ws = integrate::PlantWs::new();
    let held = Held::zero();
    for _ in 0..steps {
        integrate::rk4_step(&plant, &mut ws, &mut x, &held, h);
    }
    (x[..n].to_vec(), x[n..2 * n].to_vec())
}
