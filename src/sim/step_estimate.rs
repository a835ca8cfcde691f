//! The integration-step check of a run: the stiffest contact mode along the commanded path
//! ([`StepEstimate`]) against the RK4 step.

use super::dynamics::{Frames, RigidBodyModel};
use super::{Environment, SimOptions, SimSetup};
use crate::linalg::{SquareBuf, cholesky_forward, cholesky_in_place};
use crate::model::MAX_JOINTS;
use crate::trajectory::CommandedPath;
use nalgebra::Matrix3;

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
pub(super) struct PathInertia {
    max_inverse_mass_normal_per_kg: f64,
    max_inverse_mass_per_kg: f64,
    max_commanded_penetration_m: f64,
}

impl PathInertia {
    /// Evaluates the commanded path at its start and every `period_s` after it, `periods` + 1
    /// samples.
    pub(super) fn along(
        model: &RigidBodyModel,
        cmd: &dyn CommandedPath,
        periods: usize,
        period_s: f64,
        env: &Environment,
    ) -> Self {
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

/// The walls `a` and `b` have the same geometry (point, normal, contact radius): the same
/// [`PathInertia`].
fn same_wall_geometry(a: &Environment, b: &Environment) -> bool {
    a.point_world_m == b.point_world_m && a.normal_world == b.normal_world && a.contact_radius_m == b.contact_radius_m
}

/// Computes the [`StepEstimate`] of a setup for an environment (the path part is the setup's
/// own when `env` has the geometry of the setup's wall, as in a k_e sweep).
pub fn step_estimate(setup: &SimSetup, env: &Environment) -> StepEstimate {
    let p = if same_wall_geometry(env, setup.environment()) {
        setup.path_inertia()
    } else {
        PathInertia::along(
            setup.model(),
            setup.commanded(),
            setup.periods(),
            setup.options().controller_period_s,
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

/// Warnings on the integration step against the run's stiffest modes known before it starts
/// (contact, sensor filter), and on a commanded path that never reaches the wall.
pub(super) fn step_warnings(o: &SimOptions, est: &StepEstimate) -> Vec<String> {
    let mut warnings = Vec::new();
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
    warnings
}

/// The warning on the integration step against the friction law's stiffness reached in a run,
/// `max_friction_viscosity_n_s_per_m`: the regularised law is viscous with up to μ f_n / v_s at
/// low slip.
pub(super) fn friction_step_warning(
    o: &SimOptions,
    max_friction_viscosity_n_s_per_m: f64,
    est: &StepEstimate,
) -> Option<String> {
    let h = o.integration_step_s;
    let rate = max_friction_viscosity_n_s_per_m * est.max_inverse_mass_per_kg;
    (h * rate > STEP_WARNING_THRESHOLD).then(|| {
        format!(
            "integration step h = {h} s is large for the friction regularisation: h·μ f_n/(v_s m_eff) reached {:.3}",
            h * rate
        )
    })
}
