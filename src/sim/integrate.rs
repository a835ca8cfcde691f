//! The plant (rigid-body dynamics + wall contact + force-sensor filter) and its fixed-step RK4
//! integration between controller samples.
//!
//! Continuous state x = (θ, θ̇, F_s): F_s is the sensor's first-order low-pass of the task force,
//! Ḟ_s = ω_c (F − F_s), ω_c = 2π f_c, integrated with the plant (absent when the sensor filter
//! is off). The equations of motion are M(θ) θ̈ + C(θ, θ̇) = τ_k + α Kv (θ̇_ref,k − θ̇) + J_cᵀ f,
//! with τ_k and θ̇_ref,k held by the controller and f the wall's force on the robot; the contact
//! force is re-evaluated at every RK4 stage. The controller period T is an integer number of
//! RK4 steps h, so torque switches (at t_k, or at t_k + delay) fall on step boundaries and RK4
//! keeps its order on every step.

use super::controller::{ControlOut, Controller, CtrlWs, Held, MAX_TASK, task_force};
use super::dynamics::{Frames, RigidBodyModel, SpatialVec, V4, sin_cos_shifted_n};
use super::environment::{Environment, WallLanes};
#[cfg(test)]
use super::lanes::baseline;
use super::lanes::{Kernel, Lane, with_avx2_fma};
use crate::kinematics::TaskSpace;
use crate::linalg::{SmallSym, ldl_n, ldl_solve_n};
use crate::model::MAX_JOINTS;
use crate::trajectory::CommandedPath;
use nalgebra::Vector3;

/// Largest continuous state: θ, θ̇ and a 6-component sensor state.
pub(crate) const MAX_STATE: usize = 2 * MAX_JOINTS + MAX_TASK;
/// The continuous state vector (first `nx` entries used).
pub(crate) type State = [f64; MAX_STATE];

/// The plant's constants.
#[derive(Debug, Clone)]
pub(crate) struct Plant<'a> {
    pub model: &'a RigidBodyModel,
    /// The wall, in the lane form of the stages ([`Environment::lanes`]).
    pub wall: WallLanes,
    pub task: TaskSpace,
    pub n: usize,
    pub m: usize,
    /// ω_c of the sensor low-pass (rad/s), if any.
    pub sensor_rate_per_s: Option<f64>,
    /// α Kv: the share of Kv acting continuously (N·m·s/rad).
    pub kv_cont: [f64; MAX_JOINTS],
    pub has_cont: bool,
}

/// Scratch space of the plant: the sin/cos anchor of the joint angles. Everything else an RK4
/// step needs (body frames, M(θ) and its factors, the stage states) is a local value of
/// compile-time size, kept in registers or on the stack of the step loop.
#[derive(Debug, Clone)]
pub(crate) struct PlantWs {
    /// The anchor θ_a (the first stage of the current controller period, or the last stage that
    /// moved more than 0.05 rad away from it) and sin/cos of it: every other stage gets its
    /// sin/cos by the addition theorem from the anchor, exact to rounding for offsets up to
    /// 0.05 rad. One libm sin_cos per joint and period instead of one per RK4 step; because the
    /// anchor is reset at every sample, the sampled map stays a function of the sample state.
    trig_q: [f64; MAX_JOINTS],
    trig_sin: [f64; MAX_JOINTS],
    trig_cos: [f64; MAX_JOINTS],
    trig_valid: bool,
}

impl PlantWs {
    pub(crate) fn new() -> Self {
        Self {
            trig_q: [0.0; MAX_JOINTS],
            trig_sin: [0.0; MAX_JOINTS],
            trig_cos: [1.0; MAX_JOINTS],
            trig_valid: false,
        }
    }

    /// Forgets the sin/cos anchor (a new controller period or an unrelated state follows).
    #[inline]
    pub(crate) fn reset_trig_anchor(&mut self) {
        self.trig_valid = false;
    }
}

/// Contact quantities at one evaluation of the plant.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StageInfo {
    pub normal_n: f64,
    /// The friction force (world, N); its magnitude is taken only where recorded.
    pub tangential_world_n: Vector3<f64>,
    pub penetration_m: f64,
    pub friction_viscosity_n_s_per_m: f64,
    /// Task force the robot applies to the environment (the sensor's input).
    pub task_force: [f64; MAX_TASK],
    pub tip_m: Vector3<f64>,
    /// M(θ) was not positive definite.
    pub singular_inertia: bool,
}

/// The continuous state of one RK4 stage for an N-joint chain: θ, θ̇ and the sensor filter
/// states (entries beyond the sensor's task dimension, or all of them without a sensor filter,
/// stay zero).
#[derive(Debug, Clone, Copy)]
struct StageState<const N: usize> {
    q: [f64; N],
    qd: [f64; N],
    fs: [f64; MAX_TASK],
}

impl<const N: usize> StageState<N> {
    #[inline(always)]
    fn zeros() -> Self {
        Self {
            q: [0.0; N],
            qd: [0.0; N],
            fs: [0.0; MAX_TASK],
        }
    }

    /// From the first 2N + `ms` entries of a full state.
    #[inline(always)]
    fn load(x: &State, ms: usize) -> Self {
        let mut s = Self::zeros();
        s.q.copy_from_slice(&x[..N]);
        s.qd.copy_from_slice(&x[N..2 * N]);
        for r in 0..MAX_TASK {
            if r < ms {
                s.fs[r] = x[2 * N + r];
            }
        }
        s
    }

    #[inline(always)]
    fn store(&self, x: &mut State, ms: usize) {
        x[..N].copy_from_slice(&self.q);
        x[N..2 * N].copy_from_slice(&self.qd);
        for r in 0..MAX_TASK {
            if r < ms {
                x[2 * N + r] = self.fs[r];
            }
        }
    }

    /// x + c k, entry by entry.
    #[inline(always)]
    fn axpy(&self, k: &Self, c: f64) -> Self {
        Self {
            q: std::array::from_fn(|i| c.mul_add(k.q[i], self.q[i])),
            qd: std::array::from_fn(|i| c.mul_add(k.qd[i], self.qd[i])),
            fs: std::array::from_fn(|i| c.mul_add(k.fs[i], self.fs[i])),
        }
    }
}

impl<'a> Plant<'a> {
    /// The chain alone: no wall within reach (a point at √f64::MAX m, zero stiffness), no sensor
    /// filter, no continuous Kv. For torque-free motion checks of the integrator.
    pub(crate) fn free(model: &'a RigidBodyModel) -> Self {
        let env = Environment {
            point_world_m: Vector3::new(f64::MAX.sqrt(), 0.0, 0.0),
            normal_world: Vector3::new(-1.0, 0.0, 0.0),
            stiffness_n_per_m: 0.0,
            damping_n_s_per_m: 0.0,
            friction_coefficient: 0.0,
            friction_velocity_scale_m_per_s: 1.0,
            contact_radius_m: 0.0,
            surface_velocity_world_m_per_s: Vector3::zeros(),
        };
        Plant {
            model,
            wall: env.lanes(),
            task: TaskSpace::Translation,
            n: model.dof(),
            m: 3,
            sensor_rate_per_s: None,
            kv_cont: [0.0; MAX_JOINTS],
            has_cont: false,
        }
    }
}

impl Plant<'_> {
    /// Number of continuous states.
    pub(crate) fn nx(&self) -> usize {
        2 * self.n + self.sensor_states()
    }

    /// Number of sensor filter states (the task dimension, or 0 without the filter).
    fn sensor_states(&self) -> usize {
        if self.sensor_rate_per_s.is_some() { self.m } else { 0 }
    }

    /// sin/cos of θ (shifted from the anchor, re-anchored out of range) and the frames at θ.
    #[inline(always)]
    fn kinematics_n<const N: usize, L: Lane>(&self, ws: &mut PlantWs, fr: &mut Frames<N, L>, q: &[f64; N]) {
        let mut sc = [(0.0, 1.0); N];
        if ws.trig_valid {
            // Shift every joint (one vectorised pass), then re-anchor the ones out of range.
            let d: [f64; N] = std::array::from_fn(|i| q[i] - ws.trig_q[i]);
            let sb: [f64; N] = std::array::from_fn(|i| ws.trig_sin[i]);
            let cb: [f64; N] = std::array::from_fn(|i| ws.trig_cos[i]);
            let (sn, cs) = sin_cos_shifted_n::<N, L>(&sb, &cb, &d);
            for i in 0..N {
                sc[i] = if d[i].abs() <= 0.05 {
                    (sn[i], cs[i])
                } else {
                    let t = q[i].sin_cos();
                    (ws.trig_sin[i], ws.trig_cos[i]) = t;
                    ws.trig_q[i] = q[i];
                    t
                };
            }
        } else {
            for i in 0..N {
                sc[i] = q[i].sin_cos();
                (ws.trig_sin[i], ws.trig_cos[i]) = sc[i];
                ws.trig_q[i] = q[i];
            }
            ws.trig_valid = true;
        }
        self.model.frames_n::<N, N, L>(q, &sc, fr);
    }

    /// Body velocities and forces (the RNEA's forward pass) at θ̇ into the frames `fr` at θ, and
    /// the contact force. Returns the stage info, the contact point and the wall's force.
    #[inline(always)]
    fn contact_from_frames_n<const N: usize, L: Lane>(
        &self,
        fr: &mut Frames<N, L>,
        qd: &[f64; N],
    ) -> (StageInfo, L, L) {
        self.model.rnea_forward::<N, false, N, L>(fr, qd, &[], true);
        let tip = fr.tip();
        let vc = fr.last_body_point_velocity_lanes(self.wall.contact_point_m(tip));
        let cf = self.wall.force(tip, vc);
        let f_env = -cf.force_world_n;
        let mut tf = [0.0; MAX_TASK];
        task_force(&self.task, f_env, cf.point_world_m - tip, &mut tf);
        let info = StageInfo {
            normal_n: cf.normal_n,
            tangential_world_n: cf.tangential_world_n.to_v4().na(),
            penetration_m: cf.penetration_m,
            friction_viscosity_n_s_per_m: cf.friction_viscosity_n_s_per_m,
            task_force: tf,
            tip_m: fr.tip_m(),
            singular_inertia: false,
        };
        (info, cf.point_world_m, cf.force_world_n)
    }

    /// Contact quantities at `x` without the dynamics (for recording samples).
    pub(crate) fn contact_at(&self, ws: &mut PlantWs, x: &State) -> StageInfo {
        ws.reset_trig_anchor();
        dispatch_n!(self.n, N => {
            let st = StageState::<N>::load(x, 0);
            let mut fr = Frames::<N>::zeroed();
            self.kinematics_n::<N, V4>(ws, &mut fr, &st.q);
            self.contact_from_frames_n::<N, V4>(&mut fr, &st.qd).0
        })
    }

    /// ẋ = f(x) under the held controller outputs.
    #[inline(always)]
    fn derivative_n<const N: usize, L: Lane>(
        &self,
        ws: &mut PlantWs,
        x: &StageState<N>,
        held: &Held,
        dx: &mut StageState<N>,
    ) -> StageInfo {
        // A fresh workspace per stage: every entry is written before it is read, so the
        // compiler keeps the frames in registers and stack slots of its choice instead of a
        // memory object that lives across the whole period.
        let fr = &mut Frames::<N, L>::zeroed();
        self.kinematics_n::<N, L>(ws, fr, &x.q);
        let (mut info, xc, f) = self.contact_from_frames_n::<N, L>(fr, &x.qd);
        // C(θ, θ̇) − J_cᵀ f: the wall's force on the last body enters the RNEA's backward pass.
        let wall = SpatialVec::force_at(xc, f);
        let mut rhs = [0.0; N];
        self.model
            .rnea_backward::<N, false, N, L>(fr, &[], Some(&wall), &mut rhs);
        // rhs = τ + α Kv (θ̇_ref − θ̇) − (C − J_cᵀ f).
        for i in 0..N {
            let mut r = held.tau[i] - rhs[i];
            if self.has_cont {
                r += self.kv_cont[i] * (held.qd_ref[i] - x.qd[i]);
            }
            rhs[i] = r;
        }
        // M(θ) after the chain from θ̇ in program order: that chain is the longer one (the
        // critical path of the stage), and independent work placed ahead of it delays it.
        let mut mm = SmallSym::<N>::zeros();
        self.model.crba_n::<N, N, L>(fr, &mut mm.a);
        if ldl_n::<N>(&mut mm).is_err() {
            info.singular_inertia = true;
            rhs = [f64::NAN; N];
        } else {
            ldl_solve_n::<N>(&mm, &mut rhs);
        }
        dx.q = x.qd;
        dx.qd = rhs;
        // All MAX_TASK lanes without a branch: the lanes beyond the sensor's states hold 0 in
        // both the force and the state, and ω_c = 0 without a sensor filter, so they get 0
        // (those lanes are never stored, see `StageState::store`).
        let wc = self.sensor_rate_per_s.unwrap_or(0.0);
        dx.fs = std::array::from_fn(|r| wc * (info.task_force[r] - x.fs[r]));
        info
    }
}

/// One classical RK4 step of size h from a fresh sin/cos anchor; returns the contact
/// quantities at the step's start.
pub(crate) fn rk4_step(plant: &Plant, ws: &mut PlantWs, x: &mut State, held: &Held, h: f64) -> StageInfo {
    ws.reset_trig_anchor();
    let ms = plant.sensor_states();
    dispatch_n!(plant.n, N => {
        let mut xs = StageState::<N>::load(x, ms);
        let info = rk4_step_n::<N, V4>(plant, ws, &mut xs, held, h);
        xs.store(x, ms);
        info
    })
}

/// One RK4 step on the compile-time-sized stage states (the four slopes never leave
/// registers); the caller keeps `x` a stage state over a whole period.
#[inline(always)]
fn rk4_step_n<const N: usize, L: Lane>(
    plant: &Plant,
    ws: &mut PlantWs,
    x: &mut StageState<N>,
    held: &Held,
    h: f64,
) -> StageInfo {
    let x0 = *x;
    let (mut k1, mut k2, mut k3, mut k4) = (
        StageState::<N>::zeros(),
        StageState::<N>::zeros(),
        StageState::<N>::zeros(),
        StageState::<N>::zeros(),
    );
    let info = plant.derivative_n::<N, L>(ws, &x0, held, &mut k1);
    plant.derivative_n::<N, L>(ws, &x0.axpy(&k1, 0.5 * h), held, &mut k2);
    plant.derivative_n::<N, L>(ws, &x0.axpy(&k2, 0.5 * h), held, &mut k3);
    plant.derivative_n::<N, L>(ws, &x0.axpy(&k3, h), held, &mut k4);
    let h6 = h / 6.0;
    let comb = |x: f64, a: f64, b: f64, c: f64, d: f64| h6.mul_add(2.0f64.mul_add(b + c, a + d), x);
    let x1 = StageState::<N> {
        q: std::array::from_fn(|i| comb(x0.q[i], k1.q[i], k2.q[i], k3.q[i], k4.q[i])),
        qd: std::array::from_fn(|i| comb(x0.qd[i], k1.qd[i], k2.qd[i], k3.qd[i], k4.qd[i])),
        fs: std::array::from_fn(|i| comb(x0.fs[i], k1.fs[i], k2.fs[i], k3.fs[i], k4.fs[i])),
    };
    *x = x1;
    info
}

/// The sampled closed loop: plant, controller and the timing of one period.
#[derive(Debug, Clone)]
pub(crate) struct ClosedLoop<'a> {
    pub plant: Plant<'a>,
    pub ctrl: Controller<'a>,
    /// RK4 step h (s).
    pub h: f64,
    /// RK4 steps per controller period, T / h.
    pub substeps: usize,
    /// RK4 steps of computation delay before τ_k replaces τ_{k−1}.
    pub delay_steps: usize,
}

/// The full state of the sampled loop at a sample instant: the map state of the monodromy.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LoopState {
    pub x: State,
    pub xh: [f64; MAX_TASK],
    /// Outputs of the previous sample, still applied during a computation delay.
    pub held_prev: Held,
}

impl LoopState {
    /// Every component zero.
    pub(crate) fn zero() -> Self {
        Self {
            x: [0.0; MAX_STATE],
            xh: [0.0; MAX_TASK],
            held_prev: Held::zero(),
        }
    }
}

/// Workspace of the loop.
#[derive(Debug, Clone)]
pub(crate) struct LoopWs {
    pub plant: PlantWs,
    pub ctrl: CtrlWs,
    /// When set, each period's integration appends f_n at the start of every step (N): the
    /// force between samples, which the samples alone do not show.
    pub normal_trace: Option<Vec<f64>>,
    /// When set, the run's full-resolution time series, fed at every step.
    pub recorder: Option<super::run::Recorder>,
}

impl LoopWs {
    pub(crate) fn new() -> Self {
        Self {
            plant: PlantWs::new(),
            ctrl: CtrlWs::new(),
            normal_trace: None,
            recorder: None,
        }
    }
}

/// What one period records at integration-step resolution.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct PeriodLog {
    /// Contact at the start of the last step (carried across periods).
    pub in_contact: bool,
    /// First contact time (s), once seen.
    pub first_contact_s: Option<f64>,
    /// Largest f_n in this period.
    pub normal_max_n: f64,
    /// Contact losses in this period.
    pub losses: u32,
    /// Largest penetration (m), whole run.
    pub max_penetration_m: f64,
    /// Largest friction viscosity (N·s/m), whole run.
    pub max_friction_viscosity: f64,
    /// M was singular somewhere.
    pub singular_inertia: bool,
}

/// The arguments of [`ClosedLoop::integrate_period`] for an N-joint chain, as a kernel for
/// [`with_avx2_fma`].
struct PeriodOp<'a, 'p, const N: usize> {
    lp: &'a ClosedLoop<'p>,
    ws: &'a mut LoopWs,
    t_k: f64,
    st: &'a mut LoopState,
    out: &'a ControlOut,
    log: &'a mut PeriodLog,
}

impl<const N: usize> Kernel for PeriodOp<'_, '_, N> {
    type Output = StageInfo;

    #[inline(always)]
    fn run<L: Lane>(self) -> StageInfo {
        let Self {
            lp,
            ws,
            t_k,
            st,
            out,
            log,
        } = self;
        lp.integrate_period_n::<N, L>(ws, t_k, st, out, log)
    }
}

impl ClosedLoop<'_> {
    /// The sensed task force at a sample: the sensor filter state, or the instantaneous contact
    /// force when the sensor has no filter.
    pub(crate) fn measured_force(&self, ws: &mut LoopWs, x: &State) -> [f64; MAX_TASK] {
        let n = self.plant.n;
        let mut f = [0.0; MAX_TASK];
        if self.plant.sensor_rate_per_s.is_some() {
            f[..self.plant.m].copy_from_slice(&x[2 * n..2 * n + self.plant.m]);
        } else {
            f = self.plant.contact_at(&mut ws.plant, x).task_force;
        }
        f
    }

    /// The controller sample at `t_k` for state `st` (advances the compensator state).
    pub(crate) fn control(&self, ws: &mut LoopWs, cmd: &dyn CommandedPath, t_k: f64, st: &mut LoopState) -> ControlOut {
        let n = self.plant.n;
        let f = self.measured_force(ws, &st.x);
        let x = st.x;
        self.ctrl
            .sample(&mut ws.ctrl, cmd, t_k, &x[..n], &x[n..2 * n], &f, &mut st.xh)
    }

    /// Integrates one controller period from t_k with the controller output `out` computed at
    /// t_k; afterwards `st` is the state at t_{k+1}. Returns the contact at t_k.
    ///
    /// The step loop runs in a copy compiled for AVX2/FMA when the CPU has both (see
    /// `super::lanes`: the same bits as the baseline copy).
    pub(crate) fn integrate_period(
        &self,
        ws: &mut LoopWs,
        t_k: f64,
        st: &mut LoopState,
        out: &ControlOut,
        log: &mut PeriodLog,
    ) -> StageInfo {
        dispatch_n!(self.plant.n, N => with_avx2_fma(PeriodOp::<N> {
            lp: self,
            ws,
            t_k,
            st,
            out,
            log,
        }))
    }

    /// [`Self::integrate_period`] compiled for the baseline target whatever the CPU: the
    /// reference the AVX2/FMA copy must match bit for bit.
    #[cfg(test)]
    pub(crate) fn integrate_period_portable(
        &self,
        ws: &mut LoopWs,
        t_k: f64,
        st: &mut LoopState,
        out: &ControlOut,
        log: &mut PeriodLog,
    ) -> StageInfo {
        dispatch_n!(self.plant.n, N => baseline(PeriodOp::<N> {
            lp: self,
            ws,
            t_k,
            st,
            out,
            log,
        }))
    }

    #[inline(always)]
    fn integrate_period_n<const N: usize, L: Lane>(
        &self,
        ws: &mut LoopWs,
        t_k: f64,
        st: &mut LoopState,
        out: &ControlOut,
        log: &mut PeriodLog,
    ) -> StageInfo {
        let mut first = None;
        log.normal_max_n = 0.0;
        log.losses = 0;
        ws.plant.reset_trig_anchor();
        let ms = self.plant.sensor_states();
        let mut x = StageState::<N>::load(&st.x, ms);
        for s in 0..self.substeps {
            let held = if s < self.delay_steps { &st.held_prev } else { &out.held };
            let start = ws.recorder.is_some().then_some(x);
            let info = rk4_step_n::<N, L>(&self.plant, &mut ws.plant, &mut x, held, self.h);
            if let (Some(rec), Some(x0)) = (&mut ws.recorder, start) {
                rec.step(t_k + s as f64 * self.h, &x0.q, &x0.qd, &info, &held.tau, out);
            }
            if let Some(trace) = &mut ws.normal_trace {
                trace.push(info.normal_n);
            }
            let touching = info.normal_n > 0.0;
            if touching && log.first_contact_s.is_none() {
                log.first_contact_s = Some(t_k + s as f64 * self.h);
            }
            if log.in_contact && !touching {
                log.losses += 1;
            }
            log.in_contact = touching;
            log.normal_max_n = log.normal_max_n.max(info.normal_n);
            log.max_penetration_m = log.max_penetration_m.max(info.penetration_m);
            log.max_friction_viscosity = log.max_friction_viscosity.max(info.friction_viscosity_n_s_per_m);
            log.singular_inertia |= info.singular_inertia;
            if first.is_none() {
                first = Some(info);
            }
        }
        x.store(&mut st.x, ms);
        st.held_prev = out.held;
        // substeps ≥ 1 is validated in the options, so the loop ran at least once.
        first.expect("at least one RK4 step per period")
    }

    /// The exact sampled map of one period (controller at t_k, then integration).
    pub(crate) fn period(&self, ws: &mut LoopWs, cmd: &dyn CommandedPath, t_k: f64, st: &mut LoopState) {
        let out = self.control(ws, cmd, t_k, st);
        let mut log = PeriodLog::default();
        self.integrate_period(ws, t_k, st, &out, &mut log);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::robot_json;
    use std::path::Path;

    /// The per-period sin/cos anchor, including its re-anchoring branch, gives the same motion
    /// as a fresh libm anchor at every step: a fast free swing of the UMN arm (15 and −20 rad/s,
    /// 0.10 and 0.14 rad per controller period of 68 steps) leaves the 0.05 rad shift range of
    /// both joints twice.
    /// Both integrate the same equations; only the rounding of sin/cos differs (a few ulps per
    /// evaluation), so after 68 steps the states agree to well below 1e-10 rad, while a wrong
    /// re-anchoring (a stale or shifted angle) would be off by the angle error itself.
    #[test]
    fn per_period_trig_anchor_matches_fresh_anchors_through_re_anchoring() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/umn/robot.json");
        let chain = robot_json::load(&p, &std::fs::read_to_string(&p).unwrap()).unwrap();
        let model = RigidBodyModel::new(&chain, Vector3::zeros());
        let plant = Plant::free(&model);
        let mut x0 = [0.0; MAX_STATE];
        x0[..4].copy_from_slice(&[0.3, -1.2, 15.0, -20.0]);
        let held = Held::zero();
        let h = 1e-4;
        let (mut fresh, mut anchored) = (x0, x0);
        let mut ws = PlantWs::new();
        for _ in 0..68 {
            rk4_step(&plant, &mut ws, &mut fresh, &held, h);
        }
        let mut ws = PlantWs::new();
        ws.reset_trig_anchor();
        let mut xs = StageState::<2>::load(&anchored, 0);
        let mut re_anchored = 0;
        for _ in 0..68 {
            let before = ws.trig_q;
            rk4_step_n::<2, V4>(&plant, &mut ws, &mut xs, &held, h);
            re_anchored += usize::from(ws.trig_q != before);
        }
        xs.store(&mut anchored, 0);
        // The first step sets the anchor; joint 2 leaves the range every 0.05 / 20 s = 25 steps.
        assert!(re_anchored >= 3, "re-anchored {re_anchored} times");
        assert!((anchored[1] - x0[1]).abs() > 0.1, "the swing is fast: {}", anchored[1]);
        for i in 0..4 {
            assert!(
                (anchored[i] - fresh[i]).abs() < 1e-10 * (1.0 + fresh[i].abs()),
                "state {i}: {} vs {}",
                anchored[i],
                fresh[i]
            );
        }
    }
}
