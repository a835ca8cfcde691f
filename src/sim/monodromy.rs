//! Linearised sampled-data stability: the monodromy matrix of one controller period at a steady
//! sliding state, its spectral radius, and the stability boundary in H0.
//!
//! **Map.** The state of the sampled loop at a sample instant is
//! z = (θ, θ̇, F_s, x_h, [τ_{k−1}, θ̇_ref,k−1]): joint state, the sensor filter state (when the
//! sensor has a filter), the compensator filter states, and — only with a computation delay —
//! the outputs of the previous sample still applied at the start of the period (with no delay
//! the torque is a function of z at the sample and the hold carries no memory). One period,
//! Φ: z_k ↦ z_{k+1}, is exactly the simulator's step (controller sample, then T/h RK4 steps).
//!
//! **Frozen sliding state.** A time-varying commanded motion has no fixed point, so the command
//! is frozen at a sliding instant t*: θ_d ≡ θ_d(t*), θ̇_d = θ̈_d = 0. Holding the robot still
//! against a still wall would put the friction law in its regularised stick regime (viscous,
//! μ f_n / v_s), a different linearisation from the run's sliding (where ∂f_t/∂f_n = −μ v̂_t is
//! what friction contributes). So by default the wall *surface* moves tangentially at minus the
//! commanded contact-point velocity at t* (a conveyor): relative sliding, friction magnitude and
//! direction are those of the run, and the loop has a true fixed point. (`sliding: false` keeps
//! the wall still.) What the frozen state omits: Coriolis terms of the actual joint velocity
//! (second order in θ̇ for the UMN's 0.74 rad/s) and the slow drift of configuration along the
//! path; t* defaults to the middle of the commanded contact.
//!
//! **Fixed point.** The loop is run at H0 = 0 to the sample nearest t*, switched to the frozen
//! command, settled for `settle_periods`, and the fixed point Φ(z*) = z* is polished by Newton's
//! method on (A − I) δ = z − Φ(z) (with the finite-difference A below); for H0 > 0 Newton starts
//! from the H0 = 0 fixed point (no forward settling, so unstable fixed points are found too).
//!
//! **Jacobian.** A = ∂Φ/∂z by central differences with per-component steps ε_i = s (1 + |z_i|),
//! s = `fd_step` (default 1e-6), checked against s = `fd_check_step` (default 1e-5): both have
//! O(ε²) truncation, so their difference bounds the error. Columns are computed in parallel.
//! The spectral radius ρ(A) comes from faer's dense eigenvalue solver; ρ < 1 is local asymptotic
//! stability of the sampled loop at that state.
//!
//! **Steady sliding of the loop as implemented.** The simulations that start in sliding and the
//! comparison of the impact transient with the certified region need the state of the real loop
//! (the command moving, the wall still) on its steady sliding motion: the state whose next two
//! periods drift uniformly, found by Newton from the frozen fixed point with the commanded joint
//! velocity added back (`steady_sliding`).
//!
//! **Boundary.** [`stability_boundary`] brackets the smallest H0 at which (a) the simulation
//! verdict is unstable and (b) ρ > 1, by doubling from an initial upper value then bisecting
//! (assumes a single crossing; reports the bracket), and gives the conservatism ratio certified
//! H0 / boundary H0.

use super::integrate::{ClosedLoop, LoopState, LoopWs};
use super::{Environment, RunVerdict, SimError, SimSetup, Start};
use crate::model::MAX_JOINTS;
use crate::trajectory::CommandedPath;
use faer::Mat;
use faer::prelude::Solve;
use rayon::prelude::*;
use serde::Serialize;

/// Options of the monodromy analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MonodromyOptions {
    /// Freeze instant t* (s); `None` = middle of the first commanded-contact interval.
    pub freeze_time_s: Option<f64>,
    /// Move the wall surface so that the frozen robot keeps sliding (default true).
    pub sliding: bool,
    /// Periods of forward settling at H0 = 0 before Newton (default 300).
    pub settle_periods: usize,
    /// Relative finite-difference step (default 1e-6).
    pub fd_step: f64,
    /// Second step for the check (default 1e-5).
    pub fd_check_step: f64,
    /// Newton tolerance on max_i |Φ(z)_i − z_i| / (1 + |z_i|) (default 1e-10).
    pub newton_tolerance: f64,
    /// Newton iteration limit (default 30).
    pub max_newton_iterations: usize,
}

impl Default for MonodromyOptions {
    fn default() -> Self {
        Self {
            freeze_time_s: None,
            sliding: true,
            settle_periods: 300,
            fd_step: 1e-6,
            fd_check_step: 1e-5,
            newton_tolerance: 1e-10,
            max_newton_iterations: 30,
        }
    }
}

/// The monodromy matrix at a frozen sliding fixed point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Monodromy {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// The sample instant t* the command was frozen at (s).
    pub freeze_time_s: f64,
    /// Names of the state components.
    pub state_labels: Vec<String>,
    /// The fixed point z*.
    pub fixed_point: Vec<f64>,
    /// max_i |Φ(z*)_i − z*_i| / (1 + |z*_i|).
    pub fixed_point_residual: f64,
    /// Normal contact force at the fixed point (N).
    pub normal_force_n: f64,
    /// A = ∂Φ/∂z at z* (row-major, dim × dim), step `fd_step`.
    pub matrix: Vec<f64>,
    /// Eigenvalues of A as (re, im).
    pub eigenvalues: Vec<[f64; 2]>,
    /// ρ(A).
    pub spectral_radius: f64,
    /// ρ of the check matrix (step `fd_check_step`).
    pub spectral_radius_check: f64,
    /// ‖A − A_check‖_F / ‖A‖_F.
    pub fd_relative_difference: f64,
}

/// A command frozen at one configuration.
struct Frozen {
    q: [f64; MAX_JOINTS],
    n: usize,
    t: f64,
}

impl CommandedPath for Frozen {
    fn dof(&self) -> usize {
        self.n
    }
    fn t_start_s(&self) -> f64 {
        self.t
    }
    fn t_end_s(&self) -> f64 {
        self.t
    }
    fn eval(&self, _t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        q.copy_from_slice(&self.q[..self.n]);
        qd.fill(0.0);
        qdd.fill(0.0);
    }
}

/// Which parts of [`LoopState`] are map states.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    ms: usize,
    nd: usize,
    ntau: usize,
    nref: usize,
}

impl Layout {
    fn of(lp: &ClosedLoop) -> Self {
        let n = lp.plant.n;
        let delay = lp.delay_steps > 0;
        Self {
            n,
            ms: if lp.plant.sensor_rate_per_s.is_some() {
                lp.plant.m
            } else {
                0
            },
            nd: lp.ctrl.n_dirs,
            ntau: if delay { n } else { 0 },
            nref: if delay && lp.plant.has_cont { n } else { 0 },
        }
    }
    fn dim(&self) -> usize {
        2 * self.n + self.ms + self.nd + self.ntau + self.nref
    }
    fn pack(&self, st: &LoopState, z: &mut [f64]) {
        let n = self.n;
        let mut o = 0;
        for v in st.x[..2 * n + self.ms].iter() {
            z[o] = *v;
            o += 1;
        }
        for v in &st.xh[..self.nd] {
            z[o] = *v;
            o += 1;
        }
        for v in &st.held_prev.tau[..self.ntau] {
            z[o] = *v;
            o += 1;
        }
        for v in &st.held_prev.qd_ref[..self.nref] {
            z[o] = *v;
            o += 1;
        }
    }
    fn unpack(&self, z: &[f64]) -> LoopState {
        let n = self.n;
        let mut st = LoopState::zero();
        let mut o = 0;
        for i in 0..2 * n + self.ms {
            st.x[i] = z[o];
            o += 1;
        }
        for j in 0..self.nd {
            st.xh[j] = z[o];
            o += 1;
        }
        for i in 0..self.ntau {
            st.held_prev.tau[i] = z[o];
            o += 1;
        }
        for i in 0..self.nref {
            st.held_prev.qd_ref[i] = z[o];
            o += 1;
        }
        st
    }
    fn labels(&self) -> Vec<String> {
        let mut v = Vec::new();
        v.extend((0..self.n).map(|i| format!("q[{i}]")));
        v.extend((0..self.n).map(|i| format!("qd[{i}]")));
        v.extend((0..self.ms).map(|i| format!("sensor_force[{i}]")));
        v.extend((0..self.nd).map(|i| format!("compensator_state[{i}]")));
        v.extend((0..self.ntau).map(|i| format!("held_tau[{i}]")));
        v.extend((0..self.nref).map(|i| format!("held_qd_ref[{i}]")));
        v
    }
}

/// The frozen loop at one H0.
struct FrozenMap<'s> {
    lp: ClosedLoop<'s>,
    cmd: Frozen,
    layout: Layout,
}

impl FrozenMap<'_> {
    fn apply(&self, ws: &mut LoopWs, z: &[f64], out: &mut [f64]) {
        let mut st = self.layout.unpack(z);
        self.lp.period(ws, &self.cmd, self.cmd.t, &mut st);
        self.layout.pack(&st, out);
    }

    /// Φ(z) followed by f_n at the start of each of the period's integration steps (the first
    /// is the sample's): `out` has dim + substeps values.
    /// The trace is switched off again afterwards (`ws` serves untraced periods too).
    fn apply_traced(&self, ws: &mut LoopWs, z: &[f64], out: &mut [f64]) {
        let d = self.layout.dim();
        ws.normal_trace = Some(Vec::with_capacity(self.lp.substeps));
        self.apply(ws, z, &mut out[..d]);
        let trace = ws.normal_trace.take().unwrap_or_default();
        out[d..].copy_from_slice(&trace);
    }

    fn jacobian(&self, z: &[f64], step: f64) -> Vec<f64> {
        fd_jacobian(&|ws, z, out| self.apply(ws, z, out), z, z.len(), step)
    }

    /// Newton's method for Φ(z) = z; returns the final scaled residual.
    fn newton(&self, z: &mut [f64], opts: &MonodromyOptions) -> Result<f64, SimError> {
        let g = |ws: &mut LoopWs, z: &[f64], out: &mut [f64]| {
            self.apply(ws, z, out);
            for (o, x) in out.iter_mut().zip(z) {
                *o -= x;
            }
        };
        let jac = |z: &[f64]| {
            let mut a = self.jacobian(z, opts.fd_step);
            let d = z.len();
            for i in 0..d {
                a[i * d + i] -= 1.0;
            }
            a
        };
        newton(&g, &jac, z, opts).map_err(|res| {
            SimError::Monodromy(format!(
                "Newton did not find the frozen fixed point (residual {res:.3e})"
            ))
        })
    }
}

/// A map of loop states (a workspace, the state, the image).
type StateMap<'f> = dyn Fn(&mut LoopWs, &[f64], &mut [f64]) + Sync + 'f;

/// ∂f/∂z by central differences with per-component steps `step` (1 + |z_j|), columns in
/// parallel (row-major, `rows` × dim: f maps the state to `rows` values).
fn fd_jacobian(f: &StateMap, z: &[f64], rows: usize, step: f64) -> Vec<f64> {
    let d = z.len();
    let cols: Vec<Vec<f64>> = (0..d)
        .into_par_iter()
        .map(|j| {
            let mut ws = LoopWs::new();
            let eps = step * (1.0 + z[j].abs());
            let (mut zp, mut zm) = (z.to_vec(), z.to_vec());
            zp[j] += eps;
            zm[j] -= eps;
            let (mut fp, mut fm) = (vec![0.0; rows], vec![0.0; rows]);
            f(&mut ws, &zp, &mut fp);
            f(&mut ws, &zm, &mut fm);
            (0..rows).map(|i| (fp[i] - fm[i]) / (2.0 * eps)).collect()
        })
        .collect();
    let mut a = vec![0.0; rows * d];
    for (j, c) in cols.iter().enumerate() {
        for i in 0..rows {
            a[i * d + j] = c[i];
        }
    }
    a
}

/// g(z) and its scaled size max_i |g_i| / (1 + |z_i|) (∞ when not finite).
fn residual(g: &StateMap, ws: &mut LoopWs, z: &[f64]) -> (Vec<f64>, f64) {
    let mut r = vec![0.0; z.len()];
    g(ws, z, &mut r);
    let scaled = r
        .iter()
        .zip(z)
        .map(|(r, x)| r.abs() / (1.0 + x.abs()))
        .fold(0.0, f64::max);
    (r, if scaled.is_nan() { f64::INFINITY } else { scaled })
}

/// Damped Newton's method for g(z) = 0 from `z` with the Jacobian `jac` (row-major); the final
/// scaled residual, or it as the error when above 10³ × the tolerance.
fn newton(g: &StateMap, jac: &dyn Fn(&[f64]) -> Vec<f64>, z: &mut [f64], opts: &MonodromyOptions) -> Result<f64, f64> {
    let d = z.len();
    let mut ws = LoopWs::new();
    let (mut r, mut res) = residual(g, &mut ws, z);
    for _ in 0..opts.max_newton_iterations {
        if res <= opts.newton_tolerance {
            return Ok(res);
        }
        let a = jac(z);
        let lhs = Mat::<f64>::from_fn(d, d, |i, j| a[i * d + j]);
        let rhs = Mat::<f64>::from_fn(d, 1, |i, _| -r[i]);
        let delta = lhs.partial_piv_lu().solve(&rhs);
        let mut accepted = false;
        let mut lambda = 1.0;
        // Damped step: halve until the residual drops (the map is smooth while in contact).
        for _ in 0..20 {
            let trial: Vec<f64> = (0..d).map(|i| z[i] + lambda * delta[(i, 0)]).collect();
            let (r2, res2) = residual(g, &mut ws, &trial);
            if res2 < res {
                z.copy_from_slice(&trial);
                r = r2;
                res = res2;
                accepted = true;
                break;
            }
            lambda *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    if res <= opts.newton_tolerance * 1e3 {
        Ok(res)
    } else {
        Err(res)
    }
}

/// The first commanded-contact interval [first, last] (s, controller samples where the commanded
/// tip penetrates the wall).
pub fn commanded_contact_interval_s(setup: &SimSetup) -> Option<[f64; 2]> {
    commanded_contact_intervals_s(setup).first().copied()
}

/// Every commanded-contact interval [first, last] (s): the maximal runs of controller samples
/// at which the commanded tip penetrates the wall, in time order.
pub fn commanded_contact_intervals_s(setup: &SimSetup) -> Vec<[f64; 2]> {
    contact_runs(setup)
        .iter()
        .map(|run| [run[0].0, run[run.len() - 1].0])
        .collect()
}

/// The steady part of each commanded-contact interval: from its first to its last controller
/// sample whose commanded penetration is at least `verdict.steady_penetration_fraction` of the
/// interval's largest, the window the simulator's verdict judges. The sampled-data certificate
/// covers these: where the commanded contact begins and ends the force goes to zero and the
/// sliding linearisation loses its meaning (contact is made or lost there).
pub fn steady_contact_intervals_s(setup: &SimSetup) -> Vec<[f64; 2]> {
    let fraction = setup.options().verdict.steady_penetration_fraction;
    contact_runs(setup)
        .iter()
        .filter_map(|run| {
            let level = fraction * run.iter().map(|s| s.1).fold(0.0, f64::max);
            let first = run.iter().find(|s| s.1 >= level)?;
            let last = run.iter().rfind(|s| s.1 >= level)?;
            Some([first.0, last.0])
        })
        .collect()
}

/// The maximal runs of controller samples (t, commanded penetration) with penetration > 0.
fn contact_runs(setup: &SimSetup) -> Vec<Vec<(f64, f64)>> {
    let n = setup.chain().dof();
    let cmd = setup.commanded();
    let t0 = cmd.t_start_s();
    let period = setup.options().controller_period_s;
    let model = setup.model();
    let mut fr = super::dynamics::Frames::new();
    let (mut q, mut qd, mut qdd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    let mut runs = Vec::new();
    let mut open: Vec<(f64, f64)> = Vec::new();
    for k in 0..=setup.periods() {
        // The last sample may round past the end (periods() floors with a tolerance).
        let t = (t0 + k as f64 * period).min(cmd.t_end_s());
        cmd.eval(t, &mut q[..n], &mut qd[..n], &mut qdd[..n]);
        model.update_frames(&q[..n], &mut fr);
        let pen = setup.environment().penetration_m(&fr.tip_m());
        if pen > 0.0 {
            open.push((t, pen));
        } else if !open.is_empty() {
            runs.push(std::mem::take(&mut open));
        }
    }
    if !open.is_empty() {
        runs.push(open);
    }
    runs
}

/// Middle of the first commanded-contact interval, rounded to a controller sample (s).
pub fn default_freeze_time_s(setup: &SimSetup) -> Option<f64> {
    let [a, b] = commanded_contact_interval_s(setup)?;
    let period = setup.options().controller_period_s;
    let t0 = setup.commanded().t_start_s();
    let k = (((a + b) / 2.0 - t0) / period).round();
    Some(t0 + k * period)
}

/// The frozen loop's ingredients shared by every H0.
pub(super) struct FrozenBase {
    env: Environment,
    /// The wall as given (the frozen loop's `env` slides its surface).
    still_env: Environment,
    /// The frozen command θ_d(t*).
    pub q_frozen: [f64; MAX_JOINTS],
    /// The freeze instant t* (s, a controller sample).
    pub t_freeze: f64,
    z0: Vec<f64>,
}

/// The loop `lp` run from the commanded start (as [`super::simulate`] does) to sample `k`.
fn run_to(setup: &SimSetup, lp: &ClosedLoop, k: usize) -> LoopState {
    let cmd = setup.commanded();
    let t0 = cmd.t_start_s();
    let period = setup.options().controller_period_s;
    let mut ws = LoopWs::new();
    let mut st = setup.initial_state();
    let out0 = lp.control(&mut ws, cmd, t0, &mut st.clone());
    st.held_prev = out0.held;
    for i in 0..k {
        lp.period(&mut ws, cmd, t0 + i as f64 * period, &mut st);
    }
    st
}

/// The deviation δz (map coordinates) of the impact run at H0 = `h0_m_per_n` on the wall `env`
/// from the steady sliding state ([`steady_sliding`]) at the controller sample nearest `t_s`,
/// with that sample's instant: where the run's state is relative to the certificate's region
/// once the impact is over.
pub fn impact_deviation(
    setup: &SimSetup,
    env: &Environment,
    h0_m_per_n: f64,
    t_s: f64,
) -> Result<(f64, Vec<f64>), SimError> {
    let steady = steady_sliding_at(setup, env, h0_m_per_n, t_s)?;
    if let Some(why) = steady.fallback {
        return Err(SimError::Monodromy(format!("at t = {} s: {why}", steady.t_s)));
    }
    let mut z = vec![0.0; steady.z.len()];
    steady
        .moving
        .layout
        .pack(&run_to(setup, &steady.moving.lp, steady.sample), &mut z);
    for (z, n) in z.iter_mut().zip(&steady.z) {
        *z -= n;
    }
    Ok((steady.t_s, z))
}

/// The frozen fixed point at H0 = 0 on the wall `env` (the setup's wall, or one of another
/// stiffness).
pub(super) fn frozen_base(
    setup: &SimSetup,
    env: &Environment,
    opts: &MonodromyOptions,
) -> Result<FrozenBase, SimError> {
    let n = setup.chain().dof();
    let cmd = setup.commanded();
    let t0 = cmd.t_start_s();
    let period = setup.options().controller_period_s;
    let t_req = match opts.freeze_time_s {
        Some(t) => t,
        None => default_freeze_time_s(setup)
            .ok_or_else(|| SimError::Monodromy("the commanded path never penetrates the wall".into()))?,
    };
    if !(t_req.is_finite() && t_req >= t0 && t_req <= cmd.t_end_s()) {
        return Err(SimError::Monodromy(format!(
            "freeze time {t_req} s is outside the commanded trajectory"
        )));
    }
    let k_star = ((t_req - t0) / period).round() as usize;
    let t_star = t0 + k_star as f64 * period;

    let lp0 = setup.closed_loop(env, 0.0);
    let mut ws = LoopWs::new();
    let mut st = run_to(setup, &lp0, k_star);

    // Freeze the command; the wall surface carries the commanded sliding velocity.
    let (mut q, mut qd, mut qdd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    cmd.eval(t_star, &mut q[..n], &mut qd[..n], &mut qdd[..n]);
    let still_env = *env;
    let mut env = *env;
    if opts.sliding {
        let model = setup.model();
        let mut fr = super::dynamics::Frames::new();
        model.update_frames(&q[..n], &mut fr);
        let xc = env.contact_point_m(&fr.tip_m());
        let mut v = nalgebra::Vector3::zeros();
        for i in 0..n {
            v += fr.point_jacobian_column(i, &xc) * qd[i];
        }
        let nrm = env.normal_world;
        env.surface_velocity_world_m_per_s = -(v - nrm * v.dot(&nrm));
    }
    let frozen = Frozen { q, n, t: t_star };
    let map0 = FrozenMap {
        lp: setup.closed_loop(&env, 0.0),
        cmd: frozen,
        layout: Layout::of(&lp0),
    };
    for _ in 0..opts.settle_periods {
        map0.lp.period(&mut ws, &map0.cmd, t_star, &mut st);
    }
    let mut z0 = vec![0.0; map0.layout.dim()];
    map0.layout.pack(&st, &mut z0);
    map0.newton(&mut z0, opts)?;
    Ok(FrozenBase {
        env,
        still_env,
        q_frozen: q,
        t_freeze: t_star,
        z0,
    })
}

fn frozen_map<'s>(setup: &'s SimSetup, base: &FrozenBase, h0: f64) -> FrozenMap<'s> {
    let lp = setup.closed_loop(&base.env, h0);
    let layout = Layout::of(&lp);
    FrozenMap {
        lp,
        cmd: Frozen {
            q: base.q_frozen,
            n: setup.chain().dof(),
            t: base.t_freeze,
        },
        layout,
    }
}

pub(super) fn spectral_radius_of(a: &[f64], d: usize) -> Result<(f64, Vec<[f64; 2]>), SimError> {
    let m = Mat::<f64>::from_fn(d, d, |i, j| a[i * d + j]);
    let ev = m
        .eigenvalues()
        .map_err(|e| SimError::Monodromy(format!("eigenvalue solver failed: {e:?}")))?;
    let ev: Vec<[f64; 2]> = ev.iter().map(|c| [c.re, c.im]).collect();
    let rho = ev.iter().map(|c| c[0].hypot(c[1])).fold(0.0, f64::max);
    Ok((rho, ev))
}

/// The frozen loop linearised at its fixed point for one H0 (no finite-difference check).
pub(super) struct Linearised {
    /// The fixed point z*.
    pub z: Vec<f64>,
    /// max_i |Φ(z*)_i − z*_i| / (1 + |z*_i|).
    pub residual: f64,
    /// A = ∂Φ/∂z at z* (row-major, dim × dim).
    pub a: Vec<f64>,
    /// f_n at the start of each integration step of the period from z* (N; the first is the
    /// sample's, [`Self::normal_force_n`]): the force between the samples, which a hold of
    /// milliseconds can swing far below its sampled value.
    pub step_forces_n: Vec<f64>,
    /// ∂(step_forces_n)/∂z at z* (row-major, steps × dim), central differences.
    pub step_force_gradients: Vec<f64>,
}

impl Linearised {
    /// Normal contact force at z* (N).
    pub fn normal_force_n(&self) -> f64 {
        self.step_forces_n[0]
    }
}

/// The fixed point for `h0` (Newton from the H0 = 0 one, the compensator started at its
/// equilibrium) and A = ∂Φ/∂z there with step `fd_step`, with the normal force at every
/// integration step of the period and its gradient (the same differences).
pub(super) fn linearise(
    setup: &SimSetup,
    base: &FrozenBase,
    h0: f64,
    opts: &MonodromyOptions,
) -> Result<Linearised, SimError> {
    let (map, z, residual) = fixed_point(setup, base, h0, opts)?;
    let d = z.len();
    let rows = d + map.lp.substeps;
    let traced = |ws: &mut LoopWs, z: &[f64], out: &mut [f64]| map.apply_traced(ws, z, out);
    let mut nominal = vec![0.0; rows];
    traced(&mut LoopWs::new(), &z, &mut nominal);
    let step_forces_n = nominal.split_off(d);
    let (s_min, f_min) = step_forces_n
        .iter()
        .copied()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one step per period");
    if f_min <= 0.0 {
        return Err(SimError::Monodromy(format!(
            "no contact at the frozen fixed point (t* = {} s) at integration step {s_min} of the period",
            base.t_freeze
        )));
    }
    let mut a = fd_jacobian(&traced, &z, rows, opts.fd_step);
    let step_force_gradients = a.split_off(d * d);
    Ok(Linearised {
        z,
        residual,
        a,
        step_forces_n,
        step_force_gradients,
    })
}

/// The frozen map at `h0` and its fixed point, with the final scaled residual: Newton from the
/// H0 = 0 fixed point with the compensator at its equilibrium for that force, or, when that
/// start is too far (a large H0 drops the force a lot, and the first Newton step leaves the
/// wall), from the state `opts.settle_periods` periods of the loop at `h0` after it.
fn fixed_point<'s>(
    setup: &'s SimSetup,
    base: &FrozenBase,
    h0: f64,
    opts: &MonodromyOptions,
) -> Result<(FrozenMap<'s>, Vec<f64>, f64), SimError> {
    let map = frozen_map(setup, base, h0);
    let mut z = base.z0.clone();
    // Start the compensator at its equilibrium for the H0 = 0 force: x_j = H0 (d_j·F).
    let mut ws = LoopWs::new();
    let mut st = map.layout.unpack(&z);
    let f = map.lp.measured_force(&mut ws, &st.x);
    for j in 0..map.layout.nd {
        let dj = &map.lp.ctrl.dirs[j];
        st.xh[j] = h0 * (0..map.lp.plant.m).map(|r| dj[r] * f[r]).sum::<f64>();
    }
    map.layout.pack(&st, &mut z);
    match map.newton(&mut z, opts) {
        Ok(residual) => Ok((map, z, residual)),
        Err(first) => {
            let mut st = map.layout.unpack(&base.z0);
            for _ in 0..opts.settle_periods {
                map.lp.period(&mut ws, &map.cmd, map.cmd.t, &mut st);
            }
            map.layout.pack(&st, &mut z);
            let residual = map.newton(&mut z, opts).map_err(|_| first)?;
            Ok((map, z, residual))
        }
    }
}

/// ρ of the one-period map at H0 = 0 in free motion, the command frozen at the controller sample
/// nearest `t_s` (the fixed point: Newton from θ = θ_d, everything else 0), with that sample's
/// instant: the frozen-time check of a trajectory that never commands contact.
pub fn free_motion_radius(setup: &SimSetup, t_s: f64, opts: &MonodromyOptions) -> Result<(f64, f64), SimError> {
    let n = setup.chain().dof();
    let cmd = setup.commanded();
    let period = setup.options().controller_period_s;
    let t0 = cmd.t_start_s();
    let k = ((t_s.clamp(t0, cmd.t_end_s()) - t0) / period).round();
    let t = (t0 + k * period).min(cmd.t_end_s());
    let (mut q, mut qd, mut qdd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    cmd.eval(t, &mut q[..n], &mut qd[..n], &mut qdd[..n]);
    let lp = setup.closed_loop(setup.environment(), 0.0);
    let layout = Layout::of(&lp);
    let map = FrozenMap {
        lp,
        cmd: Frozen { q, n, t },
        layout,
    };
    let mut st = LoopState::zero();
    st.x[..n].copy_from_slice(&q[..n]);
    let mut z = vec![0.0; layout.dim()];
    layout.pack(&st, &mut z);
    map.newton(&mut z, opts)?;
    let a = map.jacobian(&z, opts.fd_step);
    Ok((t, spectral_radius_of(&a, layout.dim())?.0))
}

/// The loop as implemented (the command as given, the wall still) for one H0, from the
/// controller sample t_k.
struct Moving<'s> {
    lp: ClosedLoop<'s>,
    cmd: &'s dyn CommandedPath,
    layout: Layout,
    t_k: f64,
    period_s: f64,
}

impl Moving<'_> {
    /// One period from the sample at `t`.
    fn apply(&self, ws: &mut LoopWs, t: f64, z: &[f64], out: &mut [f64]) {
        let mut st = self.layout.unpack(z);
        self.lp.period(ws, self.cmd, t, &mut st);
        self.layout.pack(&st, out);
    }

    /// The second difference over the next two periods, Φ_{k+1}(Φ_k(z)) − 2 Φ_k(z) + z.
    fn drift_change(&self, ws: &mut LoopWs, z: &[f64], out: &mut [f64]) {
        let mut z1 = vec![0.0; z.len()];
        self.apply(ws, self.t_k, z, &mut z1);
        self.apply(ws, self.t_k + self.period_s, &z1, out);
        for ((o, z1), z) in out.iter_mut().zip(&z1).zip(z) {
            *o += z - 2.0 * z1;
        }
    }
}

/// The steady sliding state of the loop as implemented at H0 = `h0` at the base's sample t_k,
/// with the loop there; when Newton does not converge, the frozen start below, with why.
///
/// With the command moving and the wall still the loop has no fixed point, but along a slowly
/// varying commanded contact its steady motion drifts uniformly over a few periods. The state is
/// therefore the z whose next two periods drift uniformly, Φ_{k+1}(Φ_k(z)) − 2 Φ_k(z) + z = 0,
/// by Newton from the frozen fixed point with the commanded joint velocity added back. That
/// start alone is not steady sliding where the commanded penetration changes: it moves the tip
/// into the wall at the commanded normal speed, which the compliant loop absorbs, and it omits
/// the damping and inertial torques of the motion; on a large H0 (a small force) the transient
/// it starts lifts the tip off the wall.
fn steady_sliding<'s>(
    setup: &'s SimSetup,
    base: &FrozenBase,
    h0: f64,
    opts: &MonodromyOptions,
) -> Result<(Moving<'s>, Vec<f64>, Option<String>), SimError> {
    let (map, mut start, _) = fixed_point(setup, base, h0, opts)?;
    let n = setup.chain().dof();
    let cmd = setup.commanded();
    let (mut q, mut qd, mut qdd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    cmd.eval(base.t_freeze, &mut q[..n], &mut qd[..n], &mut qdd[..n]);
    for i in 0..n {
        start[n + i] += qd[i];
    }
    let period_s = setup.options().controller_period_s;
    let moving = Moving {
        lp: setup.closed_loop(&base.still_env, h0),
        cmd,
        layout: map.layout,
        t_k: base.t_freeze,
        period_s,
    };
    if base.t_freeze + 2.0 * period_s > cmd.t_end_s() {
        let why = format!(
            "t = {} s is less than two controller periods before the end of the command",
            base.t_freeze
        );
        return Ok((moving, start, Some(why)));
    }
    let g = |ws: &mut LoopWs, z: &[f64], out: &mut [f64]| moving.drift_change(ws, z, out);
    let mut z = start.clone();
    match newton(&g, &|z| fd_jacobian(&g, z, z.len(), opts.fd_step), &mut z, opts) {
        Ok(_) => Ok((moving, z, None)),
        Err(res) => {
            let why = format!("Newton did not find the steady sliding state (residual {res:.3e})");
            Ok((moving, start, Some(why)))
        }
    }
}

/// The steady sliding state at one controller sample ([`steady_sliding_at`]).
struct SteadyAt<'s> {
    /// The sample's index from the commanded start and its instant (s).
    sample: usize,
    t_s: f64,
    moving: Moving<'s>,
    /// The state (map coordinates).
    z: Vec<f64>,
    /// Why `z` is only the frozen fixed point with the commanded velocity.
    fallback: Option<String>,
}

/// [`steady_sliding`] at H0 = `h0` on the wall `env` at the controller sample nearest `t_s`.
fn steady_sliding_at<'s>(setup: &'s SimSetup, env: &Environment, h0: f64, t_s: f64) -> Result<SteadyAt<'s>, SimError> {
    let opts = MonodromyOptions {
        freeze_time_s: Some(t_s),
        ..MonodromyOptions::default()
    };
    let base = frozen_base(setup, env, &opts)?;
    let (moving, z, fallback) = steady_sliding(setup, &base, h0, &opts)?;
    Ok(SteadyAt {
        sample: ((base.t_freeze - setup.commanded().t_start_s()) / moving.period_s).round() as usize,
        t_s: base.t_freeze,
        moving,
        z,
        fallback,
    })
}

/// Where a sliding start begins: the controller sample, the loop state, its deviation from the
/// steady sliding state, and why it is only the frozen fixed point with the commanded velocity
/// when the steady sliding state was not found.
pub(crate) struct SlidingStart {
    pub sample: usize,
    /// The sample's instant (s).
    pub t_s: f64,
    pub state: LoopState,
    /// The push, state − steady state (map coordinates, see [`impact_deviation`]).
    pub deviation: Vec<f64>,
    pub fallback: Option<String>,
}

/// The loop state on the steady sliding motion at H0 = `h0_m_per_n` on the wall `env` at the
/// controller sample nearest `t_s` ([`steady_sliding`]), the tip then pushed into the wall by
/// `push_fraction` of its compression (the smallest joint displacement that does it, to first
/// order) so that the run has a deviation to grow or decay.
pub(crate) fn sliding_state(
    setup: &SimSetup,
    env: &Environment,
    t_s: f64,
    h0_m_per_n: f64,
    push_fraction: f64,
) -> Result<SlidingStart, SimError> {
    let steady = steady_sliding_at(setup, env, h0_m_per_n, t_s)?;
    let layout = steady.moving.layout;
    let mut state = layout.unpack(&steady.z);
    let n = setup.chain().dof();
    let mut ws = LoopWs::new();
    let f_n = steady.moving.lp.plant.contact_at(&mut ws.plant, &state.x).normal_n;
    let push_m = push_fraction * f_n.max(0.0) / env.stiffness_n_per_m;
    let grad = penetration_gradient(setup, env, &state.x[..n]);
    let g2: f64 = grad[..n].iter().map(|g| g * g).sum();
    let mut deviation = vec![0.0; steady.z.len()];
    if g2 > 0.0 {
        for i in 0..n {
            deviation[i] = push_m * grad[i] / g2;
            state.x[i] += deviation[i];
        }
    }
    Ok(SlidingStart {
        sample: steady.sample,
        t_s: steady.t_s,
        state,
        deviation,
        fallback: steady.fallback.map(|why| {
            format!(
                "sliding start at t = {} s: {why}; started from the frozen fixed point with the commanded velocity",
                steady.t_s
            )
        }),
    })
}

/// The deviation δz (map coordinates) of the sliding start at H0 = `h0_m_per_n` on the wall
/// `env` pushed by `push_fraction` ([`sliding_state`]) from the steady sliding state, with the
/// sample's instant: where the start is relative to the certificate's region.
pub fn sliding_deviation(
    setup: &SimSetup,
    env: &Environment,
    h0_m_per_n: f64,
    t_s: f64,
    push_fraction: f64,
) -> Result<(f64, Vec<f64>), SimError> {
    let start = sliding_state(setup, env, t_s, h0_m_per_n, push_fraction)?;
    if let Some(why) = start.fallback {
        return Err(SimError::Monodromy(why));
    }
    Ok((start.t_s, start.deviation))
}

/// ∂(penetration)/∂θ at the configuration `q` (m per joint unit): −n · ∂(tip)/∂θ_i.
fn penetration_gradient(setup: &SimSetup, env: &Environment, q: &[f64]) -> [f64; MAX_JOINTS] {
    let mut fr = super::dynamics::Frames::new();
    setup.model().update_frames(q, &mut fr);
    let tip = fr.tip_m();
    let mut grad = [0.0; MAX_JOINTS];
    for (i, g) in grad.iter_mut().enumerate().take(q.len()) {
        *g = -env.normal_world.dot(&fr.point_jacobian_column(i, &tip));
    }
    grad
}

pub(super) fn monodromy_from_base(
    setup: &SimSetup,
    base: &FrozenBase,
    h0: f64,
    opts: &MonodromyOptions,
) -> Result<Monodromy, SimError> {
    let lin = linearise(setup, base, h0, opts)?;
    let map = frozen_map(setup, base, h0);
    let d = map.layout.dim();
    let a2 = map.jacobian(&lin.z, opts.fd_check_step);
    let normal_force_n = lin.normal_force_n();
    let (rho, ev) = spectral_radius_of(&lin.a, d)?;
    let (rho2, _) = spectral_radius_of(&a2, d)?;
    let num: f64 = lin
        .a
        .iter()
        .zip(&a2)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt();
    let den: f64 = lin.a.iter().map(|x| x * x).sum::<f64>().sqrt();
    Ok(Monodromy {
        h0_m_per_n: h0,
        freeze_time_s: base.t_freeze,
        state_labels: map.layout.labels(),
        fixed_point: lin.z,
        fixed_point_residual: lin.residual,
        normal_force_n,
        matrix: lin.a,
        eigenvalues: ev,
        spectral_radius: rho,
        spectral_radius_check: rho2,
        fd_relative_difference: if den > 0.0 { num / den } else { 0.0 },
    })
}

/// The monodromy matrix and spectral radius at the frozen sliding state for one H0.
pub fn monodromy(setup: &SimSetup, h0_m_per_n: f64, opts: &MonodromyOptions) -> Result<Monodromy, SimError> {
    SimError::check_h0(h0_m_per_n)?;
    let base = frozen_base(setup, setup.environment(), opts)?;
    monodromy_from_base(setup, &base, h0_m_per_n, opts)
}

/// Options of [`stability_boundary`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoundaryOptions {
    /// First upper guess for the boundary (m/N), doubled until unstable.
    pub initial_upper_m_per_n: f64,
    /// Bisection stops when (hi − lo) ≤ tol · hi (default 1e-3).
    pub relative_tolerance: f64,
    /// Doublings before giving up on finding an unstable H0 (default 12).
    pub max_doublings: usize,
    /// Freeze instants of the spectral analysis when `monodromy.freeze_time_s` is `None`: this
    /// many points spread evenly over the central 60 % of the first commanded-contact interval
    /// (default 5); the boundary is the smallest over them. A single freeze point can miss the
    /// part of the path where the loop is weakest.
    pub freeze_points: usize,
    /// The monodromy analysis.
    pub monodromy: MonodromyOptions,
    /// How the simulations of the bisection start (default [`Start::Impact`]).
    pub start: Start,
}

impl BoundaryOptions {
    /// Defaults with an initial upper guess (e.g. twice the certified H0).
    pub fn with_upper(initial_upper_m_per_n: f64) -> Self {
        Self {
            initial_upper_m_per_n,
            relative_tolerance: 1e-3,
            max_doublings: 12,
            freeze_points: 5,
            monodromy: MonodromyOptions::default(),
            start: Start::Impact,
        }
    }
}

/// A bracket [stable, unstable] of the stability boundary in H0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bracket {
    /// Largest H0 found stable (m/N); `None` if H0 = 0 is already unstable.
    pub stable_h0_m_per_n: Option<f64>,
    /// Smallest H0 found unstable (m/N); `None` if none was found up to the search limit.
    pub unstable_h0_m_per_n: Option<f64>,
    /// Evaluations used.
    pub evaluations: usize,
}

impl Bracket {
    /// The boundary estimate: the bracket's midpoint (0 if H0 = 0 is unstable).
    pub fn estimate_m_per_n(&self) -> Option<f64> {
        match (self.stable_h0_m_per_n, self.unstable_h0_m_per_n) {
            (Some(a), Some(b)) => Some(0.5 * (a + b)),
            (None, Some(_)) => Some(0.0),
            _ => None,
        }
    }
}

/// The actual stability boundary of the sampled loop in H0, from simulation verdicts and from
/// the spectral radius at the frozen sliding state, with the conservatism of a certified H0.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StabilityBoundary {
    /// The certified H0 compared (m/N).
    pub certified_h0_m_per_n: f64,
    /// Bracket from simulation verdicts (unstable = verdict `unstable`).
    pub simulation: Bracket,
    /// Bracket from ρ(monodromy) = 1 at the most restrictive freeze instant.
    pub spectral: Bracket,
    /// That freeze instant (s).
    pub freeze_time_s: f64,
    /// The spectral bracket at every freeze instant analysed, (t*, bracket).
    pub spectral_per_freeze_time: Vec<(f64, Bracket)>,
    /// Spectral radius at the two ends of the spectral bracket.
    pub spectral_radius_at_bracket: [Option<f64>; 2],
    /// certified H0 / simulation boundary estimate.
    pub conservatism_simulation: Option<f64>,
    /// certified H0 / spectral boundary estimate.
    pub conservatism_spectral: Option<f64>,
}

/// Brackets the smallest H0 ≥ 0 at which `unstable` holds: H0 = 0 first, then `upper`
/// doubled until unstable (at most `opts.max_doublings` times), then bisection to
/// `opts.relative_tolerance` (assumes one crossing).
pub fn bisect(
    upper: f64,
    opts: &BoundaryOptions,
    mut unstable: impl FnMut(f64) -> Result<bool, SimError>,
) -> Result<Bracket, SimError> {
    let mut evals = 1;
    if unstable(0.0)? {
        return Ok(Bracket {
            stable_h0_m_per_n: None,
            unstable_h0_m_per_n: Some(0.0),
            evaluations: evals,
        });
    }
    let mut lo = 0.0;
    let mut hi = upper;
    let mut doublings = 0;
    loop {
        evals += 1;
        if unstable(hi)? {
            break;
        }
        lo = hi;
        hi *= 2.0;
        doublings += 1;
        if doublings > opts.max_doublings {
            return Ok(Bracket {
                stable_h0_m_per_n: Some(lo),
                unstable_h0_m_per_n: None,
                evaluations: evals,
            });
        }
    }
    while hi - lo > opts.relative_tolerance * hi {
        let mid = 0.5 * (lo + hi);
        evals += 1;
        if unstable(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Bracket {
        stable_h0_m_per_n: Some(lo),
        unstable_h0_m_per_n: Some(hi),
        evaluations: evals,
    })
}

/// Brackets the stability boundary in H0 by bisection over simulation verdicts (a run is
/// unstable when its verdict is `unstable`; `inconclusive` counts as not unstable) and over
/// ρ(monodromy) > 1, and compares a certified H0 with both.
pub fn stability_boundary(
    setup: &SimSetup,
    certified_h0_m_per_n: f64,
    opts: &BoundaryOptions,
) -> Result<StabilityBoundary, SimError> {
    if !(opts.initial_upper_m_per_n.is_finite() && opts.initial_upper_m_per_n > 0.0) {
        return Err(SimError::InvalidH0(opts.initial_upper_m_per_n));
    }
    let simulation = bisect(opts.initial_upper_m_per_n, opts, |h0| {
        let k = setup.environment().stiffness_n_per_m;
        Ok(super::simulate_with(setup, k, h0, opts.start).verdict() == RunVerdict::Unstable)
    })?;
    let times: Vec<Option<f64>> = match opts.monodromy.freeze_time_s {
        Some(t) => vec![Some(t)],
        None => {
            let [a, b] = commanded_contact_interval_s(setup)
                .ok_or_else(|| SimError::Monodromy("the commanded path never penetrates the wall".into()))?;
            let k = opts.freeze_points.max(1);
            (0..k)
                .map(|i| Some(a + (b - a) * (0.2 + 0.6 * if k == 1 { 0.5 } else { i as f64 / (k - 1) as f64 })))
                .collect()
        }
    };
    let mut per_point = Vec::new();
    let mut worst: Option<(FrozenBase, Bracket)> = None;
    for t in times {
        let mo = MonodromyOptions {
            freeze_time_s: t,
            ..opts.monodromy
        };
        let base = frozen_base(setup, setup.environment(), &mo)?;
        let br = bisect(opts.initial_upper_m_per_n, opts, |h0| {
            Ok(monodromy_from_base(setup, &base, h0, &mo)?.spectral_radius > 1.0)
        })?;
        per_point.push((base.t_freeze, br));
        let key = |b: &Bracket| b.estimate_m_per_n().unwrap_or(f64::INFINITY);
        if worst.as_ref().is_none_or(|(_, w)| key(&br) < key(w)) {
            worst = Some((base, br));
        }
    }
    // At least one freeze time was analysed (the list is never empty).
    let (base, spectral) = worst.expect("at least one freeze time");
    let rho = |h: Option<f64>| -> Option<f64> {
        let mo = MonodromyOptions {
            freeze_time_s: Some(base.t_freeze),
            ..opts.monodromy
        };
        h.and_then(|h| monodromy_from_base(setup, &base, h, &mo).ok())
            .map(|m| m.spectral_radius)
    };
    let spectral_radius_at_bracket = [rho(spectral.stable_h0_m_per_n), rho(spectral.unstable_h0_m_per_n)];
    let ratio = |b: &Bracket| {
        b.estimate_m_per_n()
            .filter(|e| *e > 0.0)
            .map(|e| certified_h0_m_per_n / e)
    };
    Ok(StabilityBoundary {
        certified_h0_m_per_n,
        conservatism_simulation: ratio(&simulation),
        conservatism_spectral: ratio(&spectral),
        simulation,
        spectral,
        freeze_time_s: base.t_freeze,
        spectral_per_freeze_time: per_point,
        spectral_radius_at_bracket,
    })
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::kinematics::TaskSpace;
    use crate::model::Compensator;
    use crate::model::{gains, robot_json};
    use crate::sim::SimOptions;
    use crate::sim::integrate::{PeriodLog, State};
    use nalgebra::Vector3;
    use std::f64::consts::PI;
    use std::path::Path;

    /// The UMN arc with closed-form inverse kinematics (see tests/sim.rs).
    struct Arc;
    impl CommandedPath for Arc {
        fn dof(&self) -> usize {
            2
        }
        fn t_start_s(&self) -> f64 {
            0.0
        }
        fn t_end_s(&self) -> f64 {
            (PI / 3.0) * 0.565 / 0.42
        }
        fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
            let (l1, l2, r) = (0.388f64, 0.398f64, 0.565f64);
            let s = t.clamp(0.0, self.t_end_s());
            let q2 = -((r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).acos();
            q[0] = -PI / 6.0 + 0.42 / r * s - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
            q[1] = q2;
            qd[0] = if (0.0..self.t_end_s()).contains(&t) {
                0.42 / r
            } else {
                0.0
            };
            qd[1] = 0.0;
            qdd[0] = 0.0;
            qdd[1] = 0.0;
        }
    }

    /// Runs `f` on the UMN study's simulation setup (committed spec files, the paper's options).
    pub(in crate::sim) fn with_umn_setup(f: impl FnOnce(&SimSetup)) {
        with_umn_wall(80_000.0, 0.4, f)
    }

    /// The UMN set-up on a wall of stiffness `k_n_per_m` and friction `mu`.
    pub(in crate::sim) fn with_umn_wall(k_n_per_m: f64, mu: f64, f: impl FnOnce(&SimSetup)) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let rp = root.join("specs/umn/robot.json");
        let chain = robot_json::load(&rp, &std::fs::read_to_string(&rp).unwrap()).unwrap();
        let gp = root.join("specs/umn/gains.json");
        let gains = gains::load_json(&gp, &std::fs::read_to_string(&gp).unwrap(), &chain).unwrap();
        let env = Environment {
            point_world_m: Vector3::new(0.53, 0.0, 0.0),
            normal_world: Vector3::new(-1.0, 0.0, 0.0),
            stiffness_n_per_m: k_n_per_m,
            damping_n_s_per_m: 0.0,
            friction_coefficient: mu,
            friction_velocity_scale_m_per_s: 1e-3,
            contact_radius_m: 0.0,
            surface_velocity_world_m_per_s: Vector3::zeros(),
        };
        let comp = Compensator::new(0.05, &[vec![1.0, 0.0]], 2).unwrap();
        let setup = SimSetup::new(
            &chain,
            &gains,
            TaskSpace::PlanarXy,
            &Arc,
            env,
            comp,
            SimOptions::paper(0.0068, 0.0001, [0.0; 3]),
        )
        .unwrap();
        f(&setup);
    }

    /// The AVX2/FMA copy of the step loop (what `integrate_period` runs on this CPU, if it has
    /// both) and the portable copy give the same bits over a whole UMN run at the paper's
    /// unstable H0 = 0.0015, through impact, sliding and contact losses, where any difference in
    /// rounding would grow. Every operation of the two is the same IEEE operation (fused
    /// multiply-adds included: libm's `fma` in the portable copy is correctly rounded too).
    #[test]
    fn avx2_fma_and_portable_step_loops_are_bit_identical() {
        with_umn_setup(|setup| {
            let lp = setup.closed_loop(setup.environment(), 0.0015);
            let start = setup.initial_state();
            let (mut a, mut b) = (start, start);
            let (mut wa, mut wb) = (LoopWs::new(), LoopWs::new());
            let mut touched = false;
            for k in 0..setup.periods() {
                let t = k as f64 * setup.options().controller_period_s;
                let oa = lp.control(&mut wa, setup.commanded(), t, &mut a);
                let ob = lp.control(&mut wb, setup.commanded(), t, &mut b);
                let (mut la, mut lb) = (PeriodLog::default(), PeriodLog::default());
                let ia = lp.integrate_period(&mut wa, t, &mut a, &oa, &mut la);
                let ib = lp.integrate_period_portable(&mut wb, t, &mut b, &ob, &mut lb);
                touched |= ia.normal_n > 0.0;
                let bits = |x: &State| x[..lp.plant.nx()].iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a.x), bits(&b.x), "period {k}");
                assert_eq!(ia.normal_n.to_bits(), ib.normal_n.to_bits(), "period {k}");
            }
            assert!(touched, "the run reaches the wall");
        });
    }

    /// The force between the samples: the traced period's first force is the contact force at z*
    /// (`Plant::contact_at`, another code path), and the step forces' gradient predicts the force
    /// at every integration step of a perturbed period to first order (the error is second order
    /// in the perturbation, far below the change itself).
    #[test]
    fn step_forces_are_linearised_between_the_samples() {
        with_umn_setup(|setup| {
            let opts = MonodromyOptions::default();
            let base = frozen_base(setup, setup.environment(), &opts).unwrap();
            let h0 = 5e-5;
            let lin = linearise(setup, &base, h0, &opts).unwrap();
            let map = frozen_map(setup, &base, h0);
            let (d, steps) = (lin.z.len(), lin.step_forces_n.len());
            assert_eq!(steps, map.lp.substeps);
            let mut ws = LoopWs::new();
            let f0 = map
                .lp
                .plant
                .contact_at(&mut ws.plant, &map.layout.unpack(&lin.z).x)
                .normal_n;
            assert!(
                (lin.step_forces_n[0] - f0).abs() <= 1e-12 * f0,
                "{} vs {f0}",
                lin.step_forces_n[0]
            );
            let delta: Vec<f64> = (0..d)
                .map(|i| 1e-6 * (1.0 + lin.z[i].abs()) * (i as f64 * 1.3).cos())
                .collect();
            let zp: Vec<f64> = lin.z.iter().zip(&delta).map(|(a, b)| a + b).collect();
            let mut out = vec![0.0; d + steps];
            map.apply_traced(&mut ws, &zp, &mut out);
            let change: Vec<f64> = (0..steps).map(|k| out[d + k] - lin.step_forces_n[k]).collect();
            let largest = change.iter().fold(0.0_f64, |m, c| m.max(c.abs()));
            assert!(largest > 1e-4, "the perturbation moves the force: {largest} N");
            for (k, c) in change.iter().enumerate() {
                let predicted: f64 = (0..d).map(|j| lin.step_force_gradients[k * d + j] * delta[j]).sum();
                assert!(
                    (c - predicted).abs() <= 1e-3 * largest,
                    "step {k}: change {c} N, predicted {predicted} N"
                );
            }
        });
    }

    /// The monodromy matrix must predict what the exact nonlinear map does to a small
    /// perturbation of the fixed point over many periods: Φ^K(z* + δ) − Φ^K(z*) ≈ A^K δ, and the
    /// perturbation's growth per period tends to ρ(A).
    #[test]
    fn monodromy_predicts_the_nonlinear_perturbation_over_many_periods() {
        with_umn_setup(|setup| {
            let opts = MonodromyOptions::default();
            let base = frozen_base(setup, setup.environment(), &opts).unwrap();
            // (H0, initial relative size, first and last period of the growth measurement): long
            // enough for the sub-dominant modes to fade; the perturbation stays far above the map's
            // rounding noise (≈ 1e-12 relative) and small enough to stay linear while it grows.
            for (h0, size, k1, k2) in [(0.0, 1e-6, 40, 80), (0.0003, 1e-9, 20, 40)] {
                let mono = monodromy_from_base(setup, &base, h0, &opts).unwrap();
                let map = frozen_map(setup, &base, h0);
                let d = map.layout.dim();
                let z = &mono.fixed_point;
                let delta0: Vec<f64> = (0..d)
                    .map(|i| size * (1.0 + z[i].abs()) * ((i as f64 * 1.7).sin() + 0.3))
                    .collect();
                let mut ws = LoopWs::new();
                let mut zk: Vec<f64> = z.iter().zip(&delta0).map(|(a, b)| a + b).collect();
                // The unperturbed orbit (z* is a fixed point only to the Newton tolerance).
                let mut orbit = z.clone();
                let mut lin = delta0.clone();
                let mut next = vec![0.0; d];
                let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
                let mut n1 = 0.0;
                let mut worst: f64 = 0.0;
                for k in 1..=k2 {
                    map.apply(&mut ws, &zk, &mut next);
                    zk.copy_from_slice(&next);
                    map.apply(&mut ws, &orbit, &mut next);
                    orbit.copy_from_slice(&next);
                    lin = (0..d)
                        .map(|i| (0..d).map(|j| mono.matrix[i * d + j] * lin[j]).sum())
                        .collect();
                    let nl: Vec<f64> = zk.iter().zip(&orbit).map(|(a, b)| a - b).collect();
                    let diff: Vec<f64> = nl.iter().zip(&lin).map(|(a, b)| a - b).collect();
                    worst = worst.max(norm(&diff) / norm(&lin));
                    if k == k1 {
                        n1 = norm(&nl);
                    }
                    if k == k2 {
                        let rate = (norm(&nl) / n1).powf(1.0 / (k2 - k1) as f64);
                        println!(
                            "H0 = {h0}: ρ = {:.4}, nonlinear growth per period {rate:.4}, max |Φ^k − A^k δ| / |A^k δ| = {worst:.2e}",
                            mono.spectral_radius
                        );
                        assert!(
                            (rate / mono.spectral_radius - 1.0).abs() < 0.05,
                            "growth {rate} vs ρ {}",
                            mono.spectral_radius
                        );
                    }
                }
                assert!(worst < 1e-3, "H0 = {h0}: linear prediction error {worst}");
            }
        });
    }
}
