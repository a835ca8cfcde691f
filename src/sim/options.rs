//! The simulation options ([`SimOptions`], [`JacobianAt`]) and their validation (the field
//! checks of [`crate::input::checks`]).

use super::verdict::VerdictOptions;
use crate::input::checks::{FieldError, non_negative, positive};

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
/// (see [`crate::settings`]); the study file's `simulation` object is their file form.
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
    /// Largest run [`SimSetup`](super::SimSetup) accepts. Not part of the model, so not
    /// serialised with it.
    #[serde(skip)]
    pub limits: RunLimits,
    /// How densely a run's full-resolution time series is recorded (an output choice, not part
    /// of the model).
    #[serde(skip)]
    pub record: Record,
}

/// How densely a run records its time series (`simulate --record`). The verdict always reads
/// the controller samples; this chooses what `timeseries.csv` and the report's force figure
/// show, so that the impact transient between samples is seen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Record {
    /// The controller samples only.
    Period,
    /// Every RK4 step.
    Step,
    /// Every `interval_s` (a multiple of the integration step).
    Interval {
        /// The interval (s).
        interval_s: f64,
    },
}

impl Default for Record {
    fn default() -> Self {
        Record::Interval {
            interval_s: crate::settings::RECORD_INTERVAL_S,
        }
    }
}

impl Record {
    /// RK4 steps between records for step `h_s`, or `None` for the controller samples only; an interval that is not a multiple of h is an error naming
    /// `field`. The default interval is coarsened, if needed, so that a run of `duration_s`
    /// keeps at most [`crate::settings::MAX_RECORDED_ROWS`] records.
    pub fn every_steps(&self, h_s: f64, duration_s: f64) -> Result<Option<usize>, String> {
        let every = match *self {
            Record::Period => return Ok(None),
            Record::Step => 1,
            Record::Interval { interval_s } => match integer_ratio(interval_s, h_s) {
                Some(k) if k >= 1 && interval_s.is_finite() => k,
                _ => {
                    return Err(format!(
                        "expected `period`, `step` or an interval in s that is a whole multiple of the integration step {h_s} s, got {interval_s}"
                    ));
                }
            },
        };
        let rows = duration_s / (every as f64 * h_s);
        let max = crate::settings::MAX_RECORDED_ROWS as f64;
        if rows <= max {
            return Ok(Some(every));
        }
        if *self == Record::default() {
            return Ok(Some((duration_s / (max * h_s)).ceil() as usize));
        }
        Err(format!(
            "{rows:.3e} records over {duration_s} s, more than {max:e}: give a coarser interval"
        ))
    }
}

/// How long one closed-loop run may be, checked before it starts (duration / step), so that a
/// tiny step or a slow trajectory is refused at once instead of running for days. The study's
/// `simulation.max_rk4_steps` and `simulation.max_controller_periods` raise them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunLimits {
    /// RK4 steps per run (bounds the time).
    pub max_rk4_steps: u64,
    /// Controller periods per run (bounds the time series' memory: one record per period).
    pub max_controller_periods: u64,
}

impl Default for RunLimits {
    fn default() -> Self {
        Self {
            max_rk4_steps: crate::settings::MAX_RK4_STEPS,
            max_controller_periods: crate::settings::MAX_CONTROLLER_PERIODS,
        }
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
            limits: RunLimits::default(),
            record: Record::default(),
        }
    }

    /// Checks every option; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("controller_period_s", self.controller_period_s)?;
        positive("integration_step_s", self.integration_step_s)?;
        if self.integration_step_s > self.controller_period_s {
            return Err(FieldError::new(
                "integration_step_s",
                format!(
                    "the integration step {} s exceeds the controller period {} s",
                    self.integration_step_s, self.controller_period_s
                ),
            ));
        }
        if integer_ratio(self.controller_period_s, self.integration_step_s).is_none() {
            return Err(FieldError::new(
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
            return Err(FieldError::new("gravity_world_m_per_s2", "expected finite numbers"));
        }
        if let Some(fc) = self.sensor_lowpass_hz {
            positive("sensor_lowpass_hz", fc)?;
        }
        non_negative("torque_delay_s", self.torque_delay_s)?;
        if self.torque_delay_s > self.controller_period_s * (1.0 + 1e-12) {
            return Err(FieldError::new(
                "torque_delay_s",
                "the computation delay cannot exceed the controller period",
            ));
        }
        if integer_ratio(self.torque_delay_s, self.integration_step_s).is_none() {
            return Err(FieldError::new(
                "torque_delay_s",
                "the computation delay must be an integer multiple of the integration step",
            ));
        }
        if !(self.kv_continuous_fraction.is_finite() && (0.0..=1.0).contains(&self.kv_continuous_fraction)) {
            return Err(FieldError::new(
                "kv_continuous_fraction",
                format!("expected a number in [0, 1], got {}", self.kv_continuous_fraction),
            ));
        }
        non_negative("model_mismatch_m", self.model_mismatch_m)?;
        non_negative("model_mismatch_c", self.model_mismatch_c)?;
        let v = &self.verdict;
        if let Some(t) = v.impact_transient_s {
            non_negative("verdict.impact_transient_s", t)?;
        }
        non_negative("verdict.end_margin_s", v.end_margin_s)?;
        if !(v.steady_penetration_fraction.is_finite() && (0.0..=1.0).contains(&v.steady_penetration_fraction)) {
            return Err(FieldError::new(
                "verdict.steady_penetration_fraction",
                "expected a number in [0, 1]",
            ));
        }
        positive("verdict.detrend_window_s", v.detrend_window_s)?;
        non_negative("verdict.oscillation_floor_fraction", v.oscillation_floor_fraction)?;
        positive("verdict.growth_ratio_threshold", v.growth_ratio_threshold)?;
        positive("verdict.divergence_joint_error_rad", v.divergence_joint_error_rad)?;
        positive("verdict.divergence_penetration_m", v.divergence_penetration_m)?;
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
