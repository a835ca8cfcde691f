//! Running the closed loop: one run ([`simulate`]) with its [`TimeSeries`] and verdict, a
//! parallel H0 × k_e [`sweep`], and the chain's [`free_motion`].

use super::controller::{Held, MAX_TASK};
use super::dynamics::RigidBodyModel;
use super::integrate::{self, LoopState, LoopWs, PeriodLog, Plant};
use super::options::check_pos;
use super::step_estimate::{STEP_WARNING_THRESHOLD, step_estimate};
use super::verdict::{self, Metrics, Verdict, VerdictReport};
use super::{Environment, SimError, SimOptions, SimSetup};
use crate::model::MAX_JOINTS;
use rayon::prelude::*;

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

/// Simulates the closed loop with compensator gain `h0_m_per_n` (m/N) over the commanded
/// trajectory, from the commanded state at its start, and classifies the run.
///
/// An invalid H0 (negative or not finite) gives a run with no samples and a divergent verdict
/// naming the problem; validate H0 at the input boundary.
pub fn simulate(setup: &SimSetup, h0_m_per_n: f64) -> SimRun {
    simulate_in(setup, setup.environment(), h0_m_per_n)
}

fn simulate_in(setup: &SimSetup, env: &Environment, h0: f64) -> SimRun {
    let n = setup.chain().dof();
    let m = setup.task().dim();
    let o = setup.options();
    let periods = setup.periods();
    let mut series = TimeSeries::with_capacity(n, m, periods + 1);
    let mut warnings = Vec::new();
    let transient = o.verdict.transient_s(setup.compensator().time_constant_s);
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
    let cmd = setup.commanded();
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
            let mut env = *setup.environment();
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
