//! [`SimSetup`]: the validated parts of a simulation (chain, gains, task space, commanded path,
//! wall, compensator, options) and the closed loop they form for one H0.

use super::controller::{Controller, MAX_TASK};
use super::dynamics::{Frames, RigidBodyModel};
use super::integrate::{ClosedLoop, LoopState, Plant};
use super::options::SimOptions;
use super::step_estimate::PathInertia;
use super::{Environment, SimError};
use crate::input::checks::{FieldError, positive};
use crate::kinematics::TaskSpace;
use crate::linalg::{SquareBuf, cholesky_in_place};
use crate::model::{Chain, Compensator, Gains, MAX_JOINTS};
use crate::trajectory::CommandedPath;
use nalgebra::Vector3;

/// Everything one simulation needs. Build with [`SimSetup::new`]; `Sync`, shared by sweeps.
pub struct SimSetup<'a> {
    chain: &'a Chain,
    gains: &'a Gains,
    task: TaskSpace,
    commanded: &'a dyn CommandedPath,
    environment: Environment,
    compensator: Compensator,
    options: SimOptions,
    model: RigidBodyModel,
    /// The path part of the step estimate on `environment`.
    path_inertia: PathInertia,
    /// RK4 steps between full-resolution records (`None`: the controller samples only).
    record_every_steps: Option<usize>,
}

impl<'a> SimSetup<'a> {
    /// Validates and assembles a simulation.
    pub fn new(
        chain: &'a Chain,
        gains: &'a Gains,
        task: TaskSpace,
        commanded: &'a dyn CommandedPath,
        environment: Environment,
        compensator: Compensator,
        options: SimOptions,
    ) -> Result<Self, SimError> {
        check_parts(chain, gains, task, commanded, &compensator)?;
        options.validate().map_err(SimError::in_object("simulation"))?;
        environment.validate().map_err(SimError::in_object("environment"))?;
        positive("tau_h_s", compensator.tau_h_s).map_err(SimError::in_object("compensator"))?;
        let (t0, t1) = (commanded.t_start_s(), commanded.t_end_s());
        if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
            return Err(SimError::TimeSpan(t0, t1));
        }
        check_run_length(&options, t1 - t0)?;
        let record_every_steps = options
            .record
            .every_steps(options.integration_step_s, t1 - t0)
            .map_err(|msg| SimError::Option {
                object: "simulation",
                error: FieldError::new("record", msg),
            })?;
        let n = chain.dof();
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
            record_every_steps,
        })
    }

    /// RK4 steps between the full-resolution records of a run (`None`: the controller samples
    /// only), from the options' [`Record`](super::Record).
    pub fn record_every_steps(&self) -> Option<usize> {
        self.record_every_steps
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
    pub fn commanded(&self) -> &dyn CommandedPath {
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

    /// The path part of the step estimate on the setup's own wall.
    pub(super) fn path_inertia(&self) -> PathInertia {
        self.path_inertia
    }

    /// The loop state at the commanded start: θ = θ_d(t_start), θ̇ = θ̇_d(t_start), filters and
    /// hold at zero.
    pub(crate) fn initial_state(&self) -> LoopState {
        let n = self.chain.dof();
        let mut st = LoopState::zero();
        let (mut q, mut qd, mut qdd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        self.commanded
            .eval(self.commanded.t_start_s(), &mut q[..n], &mut qd[..n], &mut qdd[..n]);
        st.x[..n].copy_from_slice(&q[..n]);
        st.x[n..2 * n].copy_from_slice(&qd[..n]);
        st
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
        let tau_h = self.compensator.tau_h_s;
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

/// Whole controller periods in the commanded span [t0_s, t1_s].
/// Refuses a run longer than the options' [`RunLimits`](super::options::RunLimits), in f64 so
/// that no count overflows on the way.
fn check_run_length(options: &SimOptions, duration_s: f64) -> Result<(), SimError> {
    let limits = options.limits;
    let periods = duration_s / options.controller_period_s;
    let steps = duration_s / options.integration_step_s;
    let refuse = |field: &str, what: &str, count: f64, limit: &str, max: u64| {
        Err(SimError::Option {
            object: "simulation",
            error: FieldError::new(
                field,
                format!(
                    "{duration_s} s of motion would take {count:.3e} {what}, more than `simulation.{limit}` = {max}: lengthen the step or shorten the trajectory, or raise the limit if this is meant"
                ),
            ),
        })
    };
    if !(periods.is_finite() && periods <= limits.max_controller_periods as f64) {
        let max = limits.max_controller_periods;
        return refuse(
            "controller_period_s",
            "controller periods",
            periods,
            "max_controller_periods",
            max,
        );
    }
    if !(steps.is_finite() && steps <= limits.max_rk4_steps as f64) {
        return refuse(
            "integration_step_s",
            "RK4 steps",
            steps,
            "max_rk4_steps",
            limits.max_rk4_steps,
        );
    }
    Ok(())
}

fn periods_of(options: &SimOptions, t0_s: f64, t1_s: f64) -> usize {
    ((t1_s - t0_s) / options.controller_period_s + 1e-9).floor() as usize
}

/// The parts' sizes against the chain and the task space (command, gains, compensator
/// directions), the gains' signs and the `full` task's characteristic length.
fn check_parts(
    chain: &Chain,
    gains: &Gains,
    task: TaskSpace,
    commanded: &dyn CommandedPath,
    compensator: &Compensator,
) -> Result<(), SimError> {
    let n = chain.dof();
    check_dim("commanded trajectory joints", n, commanded.dof())?;
    check_dim("kp gains", n, gains.kp_nm_per_rad.len())?;
    check_dim("kv gains", n, gains.kv_nm_s_per_rad.len())?;
    if gains
        .kp_nm_per_rad
        .iter()
        .chain(&gains.kv_nm_s_per_rad)
        .any(|g| !(g.is_finite() && *g > 0.0))
    {
        return Err(SimError::Option {
            object: "gains",
            error: FieldError::new("kp/kv", "gains must be finite and > 0"),
        });
    }
    let m = task.dim();
    for (i, d) in compensator.directions_task.iter().enumerate() {
        check_dim(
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
            error: FieldError::new("characteristic_length_m", "expected > 0"),
        });
    }
    Ok(())
}

/// `got` is the `expected` size of `what`.
fn check_dim(what: &str, expected: usize, got: usize) -> Result<(), SimError> {
    if expected == got {
        Ok(())
    } else {
        Err(SimError::Dimension {
            what: what.into(),
            expected,
            got,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::RunLimits;

    fn field_of(r: Result<(), SimError>) -> String {
        match r {
            Err(SimError::Option { object, error }) => format!("{object}.{}", error.field),
            other => panic!("expected a refused option, got {other:?}"),
        }
    }

    #[test]
    fn runs_longer_than_the_limits_are_refused_before_they_start() {
        let umn = SimOptions::paper(0.0068, 1e-4, [0.0; 3]);
        assert!(check_run_length(&umn, 1.408).is_ok());
        let tiny_step = SimOptions::paper(0.0068, 1e-16, [0.0; 3]);
        assert_eq!(
            field_of(check_run_length(&tiny_step, 1.408)),
            "simulation.integration_step_s"
        );
        let tiny_period = SimOptions::paper(1e-9, 1e-9, [0.0; 3]);
        assert_eq!(
            field_of(check_run_length(&tiny_period, 1.408)),
            "simulation.controller_period_s"
        );
        assert_eq!(
            field_of(check_run_length(&umn, f64::INFINITY)),
            "simulation.controller_period_s"
        );
        // 1.408 s / 1e-9 s = 1.408e9 periods and steps: accepted once both limits allow them.
        let raised = SimOptions {
            limits: RunLimits {
                max_rk4_steps: 2_000_000_000,
                max_controller_periods: 2_000_000_000,
            },
            ..tiny_period
        };
        assert!(check_run_length(&raised, 1.408).is_ok());
        // The limits are exact: 14 080 steps at 1e-4 s pass with a limit of 14 081, not 14 079.
        let limit = |steps| SimOptions {
            limits: RunLimits {
                max_rk4_steps: steps,
                ..RunLimits::default()
            },
            ..umn
        };
        assert!(check_run_length(&limit(14_081), 1.408).is_ok());
        assert!(check_run_length(&limit(14_079), 1.408).is_err());
    }
}
