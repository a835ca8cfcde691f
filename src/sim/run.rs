//! Running the closed loop: one run ([`simulate`]) with its [`TimeSeries`] and verdict, a
//! parallel H0 × k_e [`sweep`], and the chain's [`free_motion`].

use super::controller::{ControlOut, Held, MAX_TASK};
use super::dynamics::RigidBodyModel;
use super::integrate::{self, LoopState, LoopWs, PeriodLog, Plant, StageInfo};
use super::step_estimate::{friction_step_warning, step_estimate, step_warnings};
use super::verdict::{self, Metrics, RunVerdict, VerdictReport};
use super::{Environment, SimError, SimOptions, SimSetup};
use crate::input::checks::positive;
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

    /// Appends the controller's sample at t_k: measured state `x` (θ then θ̇), its outputs and
    /// the commanded penetration.
    fn push_sample(&mut self, t_k: f64, x: &[f64], out: &ControlOut, commanded_penetration_m: f64) {
        let (n, m) = (self.dof, self.task_dim);
        self.t_s.push(t_k);
        self.q.extend_from_slice(&x[..n]);
        self.qd.extend_from_slice(&x[n..2 * n]);
        self.q_desired.extend_from_slice(&out.q_des[..n]);
        self.delta_x_task_m.extend_from_slice(&out.delta_x[..m]);
        self.tau.extend_from_slice(&out.held.tau[..n]);
        self.commanded_penetration_m.push(commanded_penetration_m);
    }

    /// Appends the contact at t_k and the period's force maximum and contact losses.
    fn push_period(&mut self, tip_world_m: &[f64], normal_n: f64, tangential_n: f64, normal_max_n: f64, losses: u32) {
        self.normal_force_max_n.push(normal_max_n);
        self.contact_losses.push(losses);
        self.tip_world_m.extend_from_slice(tip_world_m);
        self.normal_force_n.push(normal_n);
        self.tangential_force_n.push(tangential_n);
    }

    /// The classifier's view of the series, with the run's extremes and fault.
    fn force_record<'a>(
        &'a self,
        first_contact_s: Option<f64>,
        max_joint_error_rad: f64,
        max_penetration_m: f64,
        fault: Option<&'a str>,
    ) -> verdict::ForceRecord<'a> {
        verdict::ForceRecord {
            t_s: &self.t_s,
            normal_force_n: &self.normal_force_n,
            normal_force_max_n: &self.normal_force_max_n,
            contact_losses: &self.contact_losses,
            commanded_penetration_m: &self.commanded_penetration_m,
            first_contact_s,
            max_joint_error_rad,
            max_penetration_m,
            fault,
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

/// The full-resolution time series of a run, fed by the integrator at every RK4 step: a
/// record every `every` steps (counted from the commanded start, so records fall on a fixed
/// grid) of the state at the step's start with the controller's held outputs; its
/// `normal_force_max_n` and `contact_losses` cover the steps until the next record, as the
/// per-period ones cover a period.
#[derive(Debug, Clone)]
pub(crate) struct Recorder {
    every: usize,
    /// Index of the next step from the commanded start.
    step: usize,
    in_contact: bool,
    /// Commanded penetration at the last controller sample (m).
    commanded_penetration_m: f64,
    series: TimeSeries,
}

impl Recorder {
    fn new(n: usize, m: usize, every: usize, first_step: usize, steps: usize) -> Self {
        Self {
            every,
            step: first_step,
            in_contact: false,
            commanded_penetration_m: 0.0,
            series: TimeSeries::with_capacity(n, m, steps / every + 2),
        }
    }

    /// One step starting at `t_s` from (θ, θ̇) with contact `info`, under torque `tau` and the
    /// controller's outputs `out`.
    #[inline]
    pub(crate) fn step(
        &mut self,
        t_s: f64,
        q: &[f64],
        qd: &[f64],
        info: &StageInfo,
        tau: &[f64; crate::model::MAX_JOINTS],
        out: &ControlOut,
    ) {
        let s = &mut self.series;
        let (n, m) = (s.dof, s.task_dim.min(MAX_TASK));
        let touching = info.normal_n > 0.0;
        let loss = u32::from(self.in_contact && !touching);
        if self.step.is_multiple_of(self.every) {
            s.t_s.push(t_s);
            s.q.extend_from_slice(&q[..n]);
            s.qd.extend_from_slice(&qd[..n]);
            s.q_desired.extend_from_slice(&out.q_des[..n]);
            s.delta_x_task_m.extend_from_slice(&out.delta_x[..m]);
            s.tau.extend_from_slice(&tau[..n]);
            s.commanded_penetration_m.push(self.commanded_penetration_m);
            s.push_period(
                info.tip_m.as_slice(),
                info.normal_n,
                info.tangential_world_n.norm(),
                info.normal_n,
                loss,
            );
        } else if let (Some(max), Some(losses)) = (s.normal_force_max_n.last_mut(), s.contact_losses.last_mut()) {
            *max = max.max(info.normal_n);
            *losses += loss;
        }
        self.in_contact = touching;
        self.step += 1;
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
    /// The time series at the controller samples (what the verdict reads).
    pub series: TimeSeries,
    /// The full-resolution time series ([`SimOptions::record`]), when it is finer than the
    /// controller samples and the run recorded it.
    #[serde(skip)]
    pub record: Option<TimeSeries>,
    /// Verdict and metrics.
    pub report: VerdictReport,
    /// Warnings (integration step, setup).
    pub warnings: Vec<String>,
}

impl SimRun {
    /// The time series to show (the CSV, the force figure): the full-resolution one when
    /// recorded, else the controller samples.
    pub fn recorded(&self) -> &TimeSeries {
        self.record.as_ref().unwrap_or(&self.series)
    }
    /// The verdict.
    pub fn verdict(&self) -> RunVerdict {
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
    simulate_in(setup, setup.environment(), h0_m_per_n, Start::Impact, true)
}

/// How a run meets the wall.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Start {
    /// From the commanded start: the approach, the impact and its transient at H0.
    Impact,
    /// In steady sliding at H0 from the controller sample nearest `at_s` (inside a commanded
    /// contact): the state of the loop as implemented whose next two periods drift uniformly,
    /// found by Newton from the frozen sliding fixed point the sampled-data certificate
    /// linearises about (see `monodromy::sliding_state`; when Newton fails, that frozen start
    /// with the commanded velocity, and a warning says so). The verdict then leaves out only the
    /// shortest transient, [`crate::settings::VERDICT_MIN_IMPACT_TRANSIENT_S`].
    Sliding {
        /// The start instant (s).
        at_s: f64,
        /// The tip starts pushed into the wall by this fraction of its steady compression
        /// (default [`crate::settings::SLIDING_START_PUSH_FRACTION`]).
        push_fraction: f64,
    },
}

impl Start {
    /// The sliding start at the instant the impact run's verdict starts judging: the first
    /// commanded contact plus the verdict's impact transient (the commanded start when the path
    /// never penetrates the wall).
    pub fn sliding_after_impact(setup: &SimSetup) -> Self {
        let o = setup.options();
        let first = super::monodromy::commanded_contact_intervals_s(setup)
            .first()
            .map_or(setup.commanded().t_start_s(), |iv| iv[0]);
        Self::sliding_at(first + o.verdict.transient_s(setup.compensator().tau_h_s))
    }

    /// The sliding start at `at_s` with the default push.
    pub fn sliding_at(at_s: f64) -> Self {
        Start::Sliding {
            at_s,
            push_fraction: crate::settings::SLIDING_START_PUSH_FRACTION,
        }
    }

    /// The same start with the push `push_fraction` (an impact start is unchanged).
    pub fn with_push(self, push_fraction: f64) -> Self {
        match self {
            Start::Sliding { at_s, .. } => Start::Sliding { at_s, push_fraction },
            Start::Impact => Start::Impact,
        }
    }

    /// True for [`Start::Impact`].
    pub fn is_impact(&self) -> bool {
        matches!(self, Start::Impact)
    }
}

/// [`simulate`] on the setup's wall with stiffness `stiffness_n_per_m`, started as `start` says.
pub fn simulate_with(setup: &SimSetup, stiffness_n_per_m: f64, h0_m_per_n: f64, start: Start) -> SimRun {
    let mut env = *setup.environment();
    env.stiffness_n_per_m = stiffness_n_per_m;
    simulate_in(setup, &env, h0_m_per_n, start, true)
}

/// [`simulate`] against the wall `env` (a sweep point's stiffness on the setup's wall); with
/// `record`, the full-resolution series too when the options ask for one.
fn simulate_in(setup: &SimSetup, env: &Environment, h0: f64, start: Start, record: bool) -> SimRun {
    let o = setup.options();
    let transient = o.verdict.transient_s(setup.compensator().tau_h_s);
    let run = |series, record, report, warnings| SimRun {
        h0_m_per_n: h0,
        environment: *env,
        options: *o,
        series,
        record,
        report,
        warnings,
    };
    // A run that never started: an empty series judged with the fault, if any.
    let not_run = |fault: Option<&str>| {
        let series = TimeSeries::with_capacity(setup.chain().dof(), setup.task().dim(), 0);
        let report = verdict::classify(&series.force_record(None, 0.0, 0.0, fault), &o.verdict, transient);
        (series, report)
    };
    if let Err(e) = SimError::check_h0(h0) {
        let msg = e.to_string();
        let (series, report) = not_run(Some(&msg));
        return run(series, None, report, vec![msg]);
    }
    let est = step_estimate(setup, env);
    let mut warnings = step_warnings(o, &est);
    let (from, transient) = match start {
        Start::Impact => (None, transient),
        Start::Sliding { at_s, push_fraction } => {
            match super::monodromy::sliding_state(setup, env, at_s, h0, push_fraction) {
                Ok(from) => {
                    warnings.extend(from.fallback);
                    (
                        Some((from.sample, from.state)),
                        crate::settings::VERDICT_MIN_IMPACT_TRANSIENT_S,
                    )
                }
                Err(e) => {
                    // No steady sliding to start from: nothing to judge.
                    let (series, report) = not_run(None);
                    warnings.push(format!("no steady sliding state at t = {at_s} s: {e}"));
                    return run(series, None, report, warnings);
                }
            }
        }
    };
    let trace = Trace::record(setup, env, h0, from, record);
    warnings.extend(friction_step_warning(o, trace.log.max_friction_viscosity, &est));
    let rec = trace.series.force_record(
        trace.log.first_contact_s,
        trace.max_joint_error_rad,
        trace.log.max_penetration_m,
        trace.fault.as_deref(),
    );
    let report = verdict::classify(&rec, &o.verdict, transient);
    run(trace.series, trace.fine, report, warnings)
}

/// A run's time series and what the classifier needs besides it.
struct Trace {
    series: TimeSeries,
    /// The full-resolution series, when recorded.
    fine: Option<TimeSeries>,
    log: PeriodLog,
    max_joint_error_rad: f64,
    fault: Option<String>,
}

impl Trace {
    /// Runs the closed loop with H0 = `h0` against `env` from the commanded start, or from
    /// `from` (a sample index and the loop state there), period by period, until the end of
    /// the command or the first fault or divergence.
    fn record(setup: &SimSetup, env: &Environment, h0: f64, from: Option<(usize, LoopState)>, record: bool) -> Self {
        let n = setup.chain().dof();
        let o = setup.options();
        let periods = setup.periods();
        let lp = setup.closed_loop(env, h0);
        let cmd = setup.commanded();
        let t0 = cmd.t_start_s();
        let (k0, mut st) = from.unwrap_or((0, setup.initial_state()));
        let mut ws = LoopWs::new();
        let substeps = lp.substeps;
        ws.recorder = setup
            .record_every_steps()
            .filter(|&every| record && every < substeps)
            .map(|every| Recorder::new(n, setup.task().dim(), every, k0 * substeps, periods * substeps));
        let mut tr = Trace {
            series: TimeSeries::with_capacity(n, setup.task().dim(), periods + 1),
            fine: None,
            log: PeriodLog::default(),
            max_joint_error_rad: 0.0,
            fault: None,
        };
        for k in k0..=periods {
            let t_k = t0 + k as f64 * o.controller_period_s;
            let out = lp.control(&mut ws, cmd, t_k, &mut st);
            if k == 0 && from.is_none() {
                st.held_prev = out.held;
            }
            let cmd_pen = env.penetration_m(&ws.ctrl.fr.tip_m());
            tr.series.push_sample(t_k, &st.x, &out, cmd_pen);
            if let Some(rec) = &mut ws.recorder {
                rec.commanded_penetration_m = cmd_pen;
            }
            for i in 0..n {
                tr.max_joint_error_rad = tr.max_joint_error_rad.max((st.x[i] - out.q_des[i]).abs());
            }
            let finite =
                st.x[..lp.plant.nx()].iter().all(|v| v.is_finite()) && out.held.tau[..n].iter().all(|v| v.is_finite());
            if out.singular && tr.fault.is_none() {
                tr.fault = Some(format!(
                    "J W Jᵀ is singular at t = {t_k:.4} s: the compensation cannot be mapped to the joints"
                ));
            }
            let stop = !finite
                || tr.fault.is_some()
                || tr.max_joint_error_rad > o.verdict.divergence_joint_error_rad
                || tr.log.max_penetration_m > o.verdict.divergence_penetration_m;
            let (info, normal_max_n, losses) = if k < periods && !stop {
                let info = lp.integrate_period(&mut ws, t_k, &mut st, &out, &mut tr.log);
                (info, tr.log.normal_max_n.max(info.normal_n), tr.log.losses)
            } else {
                let info = lp.plant.contact_at(&mut ws.plant, &st.x);
                if let Some(rec) = &mut ws.recorder {
                    rec.step(t_k, &st.x[..n], &st.x[n..2 * n], &info, &out.held.tau, &out);
                }
                (info, info.normal_n, 0)
            };
            tr.series.push_period(
                info.tip_m.as_slice(),
                info.normal_n,
                info.tangential_world_n.norm(),
                normal_max_n,
                losses,
            );
            if !finite && tr.fault.is_none() {
                tr.fault = Some(format!("non-finite state at t = {t_k:.4} s"));
            }
            if tr.log.singular_inertia && tr.fault.is_none() {
                tr.fault = Some("the joint-space inertia became singular".into());
            }
            if stop {
                break;
            }
        }
        tr.fine = ws.recorder.take().map(|r| r.series);
        tr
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
        SimError::check_h0(h0)?;
    }
    for &k in stiffnesses_n_per_m {
        positive("stiffness_n_per_m", k).map_err(SimError::in_object("environment"))?;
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
            let run = simulate_in(setup, &env, h0, Start::Impact, false);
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
