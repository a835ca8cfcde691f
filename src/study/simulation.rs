//! Study-file forms of the simulation inputs: the `environment` and `simulation` objects, with
//! `deny_unknown_fields` and validation into [`Environment`] and [`SimOptions`]. Errors are
//! [`InputError`]s naming the dotted field, e.g. `environment.stiffness_n_per_m`.
//!
//! ```json
//! "environment": {
//!   "wall": { "point_world_m": [0.53, 0, 0], "normal_world": [-1, 0, 0] },
//!   "stiffness_n_per_m": 80000, "friction_coefficient": 0.4 },
//! "simulation": { "controller_period_s": 0.0068, "integration_step_s": 0.0001,
//!                 "gravity_world_m_per_s2": [0, 0, 0] }
//! ```
//!
//! Physical inputs without a universal value (wall geometry, stiffness, μ, T, h, gravity) are
//! required. The modelling options default to the paper as written ([`crate::settings`]): wall
//! damping 0 (pure spring), a point contact, and the defaults listed there. Every effective
//! value is echoed in each run's summary ([`crate::sim::SimRun::options`],
//! [`crate::sim::SimRun::environment`]), so none is silent.

use crate::input::InputError;
use crate::input::checks::FieldError;
use crate::settings::{PAPER_FRICTION_VELOCITY_SCALE_M_PER_S, PAPER_SENSOR_LOWPASS_HZ};
use crate::sim::verdict::VerdictOptions;
use crate::sim::{Environment, JacobianAt, Record, RunLimits, SimOptions, WallRanges};
use nalgebra::Vector3;
use serde::Deserialize;
use std::path::Path;

/// The wall plane.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// A point of the wall surface (world, m).
    pub point_world_m: [f64; 3],
    /// Outward normal (world), from the wall towards free space; normalised on load.
    pub normal_world: [f64; 3],
}

/// The `environment` object.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// The wall plane.
    pub wall: WallDto,
    /// Contact stiffness k_e (N/m), > 0.
    pub stiffness_n_per_m: f64,
    /// Uncertain wall: [lo, hi] (N/m), 0 < lo ≤ hi, containing `stiffness_n_per_m`; the
    /// sampled-data certificate must hold for every k_e in it. Absent: the single k_e.
    #[serde(default)]
    pub stiffness_range_n_per_m: Option<[f64; 2]>,
    /// Contact damping (N·s/m), ≥ 0; default 0 (the paper's pure-spring wall).
    #[serde(default)]
    pub damping_n_s_per_m: f64,
    /// Coulomb friction coefficient μ, ≥ 0.
    pub friction_coefficient: f64,
    /// Uncertain friction: [lo, hi], 0 ≤ lo ≤ hi ≤ 2, containing `friction_coefficient`; the
    /// sampled-data certificate must hold for every μ in it. Absent: the single μ.
    #[serde(default)]
    pub friction_coefficient_range: Option<[f64; 2]>,
    /// tanh regularisation velocity v_s (m/s), > 0; default
    /// [`PAPER_FRICTION_VELOCITY_SCALE_M_PER_S`].
    #[serde(default = "default_vs")]
    pub friction_velocity_scale_m_per_s: f64,
    /// Radius of a spherical end effector centred on the tip point (m), ≥ 0; default 0 (the tip
    /// point itself touches the wall).
    #[serde(default)]
    pub contact_radius_m: f64,
}

fn default_vs() -> f64 {
    PAPER_FRICTION_VELOCITY_SCALE_M_PER_S
}
fn yes() -> bool {
    true
}
fn one() -> f64 {
    1.0
}
fn default_sensor() -> Option<f64> {
    Some(PAPER_SENSOR_LOWPASS_HZ)
}

/// The `simulation.verdict` object: classifier thresholds (see [`crate::sim::verdict`]); each
/// absent one takes its default from [`crate::settings`] (`VERDICT_*`).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct VerdictDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// Impact transient (s); default the larger of
    /// [`crate::settings::VERDICT_MIN_IMPACT_TRANSIENT_S`] and
    /// [`crate::settings::VERDICT_IMPACT_TRANSIENT_TAU_H`] τ_h.
    #[serde(default)]
    pub impact_transient_s: Option<f64>,
    /// Steady-window end margin (s).
    #[serde(default)]
    pub end_margin_s: Option<f64>,
    /// Steady-window penetration fraction.
    #[serde(default)]
    pub steady_penetration_fraction: Option<f64>,
    /// Detrending window (s).
    #[serde(default)]
    pub detrend_window_s: Option<f64>,
    /// Oscillation floor (fraction of the mean force).
    #[serde(default)]
    pub oscillation_floor_fraction: Option<f64>,
    /// Growth ratio threshold.
    #[serde(default)]
    pub growth_ratio_threshold: Option<f64>,
    /// Contact losses a stable run may have.
    #[serde(default)]
    pub max_contact_losses: Option<u32>,
    /// Divergence joint error (rad).
    #[serde(default)]
    pub divergence_joint_error_rad: Option<f64>,
    /// Divergence penetration (m).
    #[serde(default)]
    pub divergence_penetration_m: Option<f64>,
}

/// The `simulation` object.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// Controller sample period T (s).
    pub controller_period_s: f64,
    /// RK4 step h (s); T must be an integer multiple of h.
    pub integration_step_s: f64,
    /// Gravity (world, m/s²).
    pub gravity_world_m_per_s2: [f64; 3],
    /// Include −Kv Δθ̇ in eq. (8); default true.
    #[serde(default = "yes")]
    pub include_kv_dtheta_dot: bool,
    /// Include the J̇ part of Δθ̇; default true.
    #[serde(default = "yes")]
    pub include_jdot_term: bool,
    /// `measured` (default) or `desired`.
    #[serde(default)]
    pub jacobian_at: JacobianAt,
    /// Sensor low-pass cut-off (Hz); default [`PAPER_SENSOR_LOWPASS_HZ`]; `null` = no filter.
    #[serde(default = "default_sensor")]
    pub sensor_lowpass_hz: Option<f64>,
    /// Computation delay (s); default 0.
    #[serde(default)]
    pub torque_delay_s: f64,
    /// Share of Kv acting continuously, in [0, 1]; default 0.
    #[serde(default)]
    pub kv_continuous_fraction: f64,
    /// M̂ = factor · M; default 1.
    #[serde(default = "one")]
    pub model_mismatch_m: f64,
    /// Ĉ = factor · C; default 1.
    #[serde(default = "one")]
    pub model_mismatch_c: f64,
    /// Classifier thresholds.
    #[serde(default)]
    pub verdict: VerdictDto,
    /// Largest run in RK4 steps; default [`MAX_RK4_STEPS`](crate::settings::MAX_RK4_STEPS).
    #[serde(default)]
    pub max_rk4_steps: Option<u64>,
    /// Largest run in controller periods; default
    /// [`MAX_CONTROLLER_PERIODS`](crate::settings::MAX_CONTROLLER_PERIODS).
    #[serde(default)]
    pub max_controller_periods: Option<u64>,
}

/// Validates an `environment` object; fields are reported as `{prefix}.field`.
pub fn environment_from_dto(file: &Path, prefix: &str, dto: &EnvironmentDto) -> Result<Environment, InputError> {
    let normal = Vector3::from(dto.wall.normal_world);
    let nn = normal.norm();
    if !nn.is_finite() || nn < 1e-12 {
        return Err(FieldError::new(
            "wall.normal_world",
            format!("expected a finite non-zero vector, got {:?}", dto.wall.normal_world),
        )
        .in_object(file, prefix));
    }
    let env = Environment {
        point_world_m: Vector3::from(dto.wall.point_world_m),
        normal_world: normal / nn,
        stiffness_n_per_m: dto.stiffness_n_per_m,
        damping_n_s_per_m: dto.damping_n_s_per_m,
        friction_coefficient: dto.friction_coefficient,
        friction_velocity_scale_m_per_s: dto.friction_velocity_scale_m_per_s,
        contact_radius_m: dto.contact_radius_m,
        surface_velocity_world_m_per_s: Vector3::zeros(),
    };
    env.validate().map_err(|e| e.in_object(file, prefix))?;
    Ok(env)
}

/// Validates the uncertain-wall ranges of `environment` (when given) against the nominal
/// values: `stiffness_range_n_per_m` finite with 0 < lo ≤ k_e ≤ hi, `friction_coefficient_range`
/// with 0 ≤ lo ≤ μ ≤ hi ≤ 2.
pub fn wall_ranges_from_dto(file: &Path, prefix: &str, dto: &EnvironmentDto) -> Result<WallRanges, InputError> {
    /// One range: its field, value, the nominal field and value it must contain, and whether a
    /// lower end is allowed (with what that means) and the largest upper end.
    struct Spec<'a> {
        field: &'a str,
        range: Option<[f64; 2]>,
        nominal: (&'a str, f64),
        lo_ok: fn(f64) -> bool,
        lo_expected: &'a str,
        hi_max: f64,
    }
    let check = |s: Spec| {
        let Some([lo, hi]) = s.range else {
            return Ok(None);
        };
        let why = if !(lo.is_finite() && hi.is_finite()) {
            Some("expected two finite numbers [lo, hi]".to_string())
        } else if !(s.lo_ok)(lo) {
            Some(format!("expected {}", s.lo_expected))
        } else if hi > s.hi_max {
            Some(format!("expected hi ≤ {}", s.hi_max))
        } else if lo > hi {
            Some("expected lo ≤ hi".to_string())
        } else if !(lo <= s.nominal.1 && s.nominal.1 <= hi) {
            Some(format!("expected a range containing {} = {}", s.nominal.0, s.nominal.1))
        } else {
            None
        };
        match why {
            Some(why) => Err(FieldError::new(s.field, format!("{why}, got [{lo}, {hi}]")).in_object(file, prefix)),
            None => Ok(Some([lo, hi])),
        }
    };
    Ok(WallRanges {
        stiffness_n_per_m: check(Spec {
            field: "stiffness_range_n_per_m",
            range: dto.stiffness_range_n_per_m,
            nominal: ("stiffness_n_per_m", dto.stiffness_n_per_m),
            lo_ok: |lo| lo > 0.0,
            lo_expected: "lo > 0 N/m",
            hi_max: f64::INFINITY,
        })?,
        friction_coefficient: check(Spec {
            field: "friction_coefficient_range",
            range: dto.friction_coefficient_range,
            nominal: ("friction_coefficient", dto.friction_coefficient),
            lo_ok: |lo| lo >= 0.0,
            lo_expected: "lo ≥ 0",
            hi_max: 2.0,
        })?,
    })
}

/// Validates a `simulation` object; fields are reported as `{prefix}.field`.
pub fn options_from_dto(file: &Path, prefix: &str, dto: &SimulationDto) -> Result<SimOptions, InputError> {
    let d = VerdictOptions::default();
    let v = &dto.verdict;
    let o = SimOptions {
        controller_period_s: dto.controller_period_s,
        integration_step_s: dto.integration_step_s,
        gravity_world_m_per_s2: dto.gravity_world_m_per_s2,
        include_kv_dtheta_dot: dto.include_kv_dtheta_dot,
        include_jdot_term: dto.include_jdot_term,
        jacobian_at: dto.jacobian_at,
        sensor_lowpass_hz: dto.sensor_lowpass_hz,
        torque_delay_s: dto.torque_delay_s,
        kv_continuous_fraction: dto.kv_continuous_fraction,
        model_mismatch_m: dto.model_mismatch_m,
        model_mismatch_c: dto.model_mismatch_c,
        verdict: VerdictOptions {
            impact_transient_s: v.impact_transient_s,
            end_margin_s: v.end_margin_s.unwrap_or(d.end_margin_s),
            steady_penetration_fraction: v.steady_penetration_fraction.unwrap_or(d.steady_penetration_fraction),
            detrend_window_s: v.detrend_window_s.unwrap_or(d.detrend_window_s),
            oscillation_floor_fraction: v.oscillation_floor_fraction.unwrap_or(d.oscillation_floor_fraction),
            growth_ratio_threshold: v.growth_ratio_threshold.unwrap_or(d.growth_ratio_threshold),
            max_contact_losses: v.max_contact_losses.unwrap_or(d.max_contact_losses),
            divergence_joint_error_rad: v.divergence_joint_error_rad.unwrap_or(d.divergence_joint_error_rad),
            divergence_penetration_m: v.divergence_penetration_m.unwrap_or(d.divergence_penetration_m),
        },
        limits: {
            let d = RunLimits::default();
            RunLimits {
                max_rk4_steps: dto.max_rk4_steps.unwrap_or(d.max_rk4_steps),
                max_controller_periods: dto.max_controller_periods.unwrap_or(d.max_controller_periods),
            }
        },
        record: Record::default(),
    };
    o.validate().map_err(|e| e.in_object(file, prefix))?;
    Ok(o)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::parse_json;

    const ENV: &str = r#"{"wall": {"point_world_m": [0.53, 0, 0], "normal_world": [-2, 0, 0]},
        "stiffness_n_per_m": 80000, "friction_coefficient": 0.4}"#;
    const SIM: &str = r#"{"controller_period_s": 0.0068, "integration_step_s": 0.0001,
        "gravity_world_m_per_s2": [0, 0, 0]}"#;

    #[test]
    fn umn_environment_and_paper_defaults() {
        let p = Path::new("study.json");
        let dto: EnvironmentDto = parse_json(p, ENV).unwrap();
        let env = environment_from_dto(p, "environment", &dto).unwrap();
        assert_eq!(env.normal_world, Vector3::new(-1.0, 0.0, 0.0));
        assert_eq!(env.damping_n_s_per_m, 0.0);
        assert_eq!(env.friction_velocity_scale_m_per_s, 1e-3);
        let dto: SimulationDto = parse_json(p, SIM).unwrap();
        let o = options_from_dto(p, "simulation", &dto).unwrap();
        assert_eq!(o.substeps(), 68);
        assert_eq!(o.sensor_lowpass_hz, Some(70.0));
        assert!(o.include_kv_dtheta_dot && o.include_jdot_term);
        assert_eq!(o, SimOptions::paper(0.0068, 0.0001, [0.0; 3]));
    }

    #[test]
    fn bad_values_name_their_field() {
        let p = Path::new("study.json");
        let cases: [(&str, &str, &str); 6] = [
            (ENV, "\"stiffness_n_per_m\": 80000", "\"stiffness_n_per_m\": -5"),
            (ENV, "[-2, 0, 0]", "[0, 0, 0]"),
            (
                ENV,
                "\"friction_coefficient\": 0.4",
                "\"friction_coefficient\": 0.4, \"friction_velocity_scale_m_per_s\": 0",
            ),
            (SIM, "0.0068", "0.00685"),
            (SIM, "0.0001", "-0.0001"),
            (SIM, "[0, 0, 0]", "[0, 0, 0], \"torque_delay_s\": 0.00005"),
        ];
        let fields = [
            "environment.stiffness_n_per_m",
            "environment.wall.normal_world",
            "environment.friction_velocity_scale_m_per_s",
            "simulation.controller_period_s",
            "simulation.integration_step_s",
            "simulation.torque_delay_s",
        ];
        for ((text, from, to), field) in cases.iter().zip(fields) {
            let t = text.replace(from, to);
            assert_ne!(&t, text);
            let err = if text == &ENV {
                let dto: EnvironmentDto = parse_json(p, &t).unwrap();
                environment_from_dto(p, "environment", &dto).unwrap_err()
            } else {
                let dto: SimulationDto = parse_json(p, &t).unwrap();
                options_from_dto(p, "simulation", &dto).unwrap_err()
            };
            assert_eq!(err.field.as_deref(), Some(field), "{err}");
        }
        let e = parse_json::<SimulationDto>(p, &SIM.replace("[0, 0, 0]", "[0, 0, 0], \"sensor_hz\": 1")).unwrap_err();
        assert!(e.message.contains("unknown field"), "{e}");
        // `null` switches the sensor filter off.
        let dto: SimulationDto =
            parse_json(p, &SIM.replace("[0, 0, 0]", "[0, 0, 0], \"sensor_lowpass_hz\": null")).unwrap();
        assert_eq!(options_from_dto(p, "simulation", &dto).unwrap().sensor_lowpass_hz, None);
    }
}
