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

use super::Commanded;
use super::controller::{ControlOut, Controller, CtrlWs, Held, MAX_TASK, task_force};
use super::dense::{SquareBuf, ldl_n, ldl_solve_n};
use super::dynamics::{Frames, RigidBodyModel, sin_cos_shifted};
use super::environment::Environment;
use crate::kinematics::TaskSpace;
use crate::model::MAX_JOINTS;
use nalgebra::Vector3;

/// Largest continuous state: θ, θ̇ and a 6-component sensor state.
pub(crate) const MAX_STATE: usize = 2 * MAX_JOINTS + MAX_TASK;
/// The continuous state vector (first `nx` entries used).
pub(crate) type State = [f64; MAX_STATE];

/// The plant's constants.
#[derive(Debug, Clone)]
pub(crate) struct Plant<'a> {
    pub model: &'a RigidBodyModel,
    pub env: Environment,
    pub task: TaskSpace,
    pub n: usize,
    pub m: usize,
    /// ω_c of the sensor low-pass (rad/s), if any.
    pub sensor_rate_per_s: Option<f64>,
    /// α Kv: the share of Kv acting continuously (N·m·s/rad).
    pub kv_cont: [f64; MAX_JOINTS],
    pub has_cont: bool,
}

/// Scratch space of the plant.
#[derive(Debug, Clone)]
pub(crate) struct PlantWs {
    pub fr: Frames,
    pub mm: SquareBuf,
    /// θ at the first stage of the current RK4 step and sin/cos of it: later stages get theirs
    /// by the addition theorem (the stage offsets are tiny), saving three sin_cos per joint.
    trig_q: [f64; MAX_JOINTS],
    trig: [(f64, f64); MAX_JOINTS],
    trig_valid: bool,
}

impl PlantWs {
    pub(crate) fn new() -> Self {
        Self {
            fr: Frames::new(),
            mm: SquareBuf::zeros(0),
            trig_q: [0.0; MAX_JOINTS],
            trig: [(0.0, 1.0); MAX_JOINTS],
            trig_valid: false,
        }
    }

    /// Forgets the stored sin/cos base (a new RK4 step or an unrelated state follows).
    #[inline]
    pub(crate) fn new_step(&mut self) {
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

impl Plant<'_> {
    /// Number of continuous states.
    pub(crate) fn nx(&self) -> usize {
        2 * self.n + if self.sensor_rate_per_s.is_some() { self.m } else { 0 }
    }

    /// Kinematics, velocities and the contact force at state `x` (no dynamics); the bias
    /// C(θ, θ̇) goes to `bias`. Returns the stage info, the contact point and the wall's force.
    #[inline(always)]
    fn contact_n<const N: usize>(
        &self,
        ws: &mut PlantWs,
        x: &State,
        bias: &mut [f64; MAX_JOINTS],
    ) -> (StageInfo, Vector3<f64>, Vector3<f64>) {
        let mut sc = [(0.0, 1.0); MAX_JOINTS];
        if ws.trig_valid {
            for i in 0..N {
                let d = x[i] - ws.trig_q[i];
                sc[i] = if d.abs() <= 0.05 {
                    sin_cos_shifted(ws.trig[i], d)
                } else {
                    x[i].sin_cos()
                };
            }
        } else {
            for i in 0..N {
                sc[i] = x[i].sin_cos();
                ws.trig[i] = sc[i];
                ws.trig_q[i] = x[i];
            }
            ws.trig_valid = true;
        }
        self.model.frames_n::<N>(&x[..N], &sc[..N], &mut ws.fr);
        // Bias C(θ, θ̇) and the body velocities in one RNEA pass.
        self.model
            .rnea_impl::<N, false>(&mut ws.fr, &x[N..2 * N], &[], true, &mut bias[..N]);
        let tip = ws.fr.tip_m;
        let xc = self.env.contact_point_m(&tip);
        let vc = ws.fr.last_body_point_velocity(&xc);
        let cf = self.env.force(&tip, &vc);
        let f_env = -cf.force_world_n;
        let moment = (cf.point_world_m - tip).cross(&f_env);
        let mut tf = [0.0; MAX_TASK];
        task_force(&self.task, &f_env, &moment, &mut tf);
        let info = StageInfo {
            normal_n: cf.normal_n,
            tangential_world_n: cf.tangential_world_n,
            penetration_m: cf.penetration_m,
            friction_viscosity_n_s_per_m: cf.friction_viscosity_n_s_per_m,
            task_force: tf,
            tip_m: tip,
            singular_inertia: false,
        };
        (info, cf.point_world_m, cf.force_world_n)
    }

    /// Contact quantities at `x` without the dynamics (for recording samples).
    pub(crate) fn contact_at(&self, ws: &mut PlantWs, x: &State) -> StageInfo {
        ws.new_step();
        let mut c = [0.0; MAX_JOINTS];
        dispatch_n!(self.n, N => self.contact_n::<N>(ws, x, &mut c).0)
    }

    /// ẋ = f(x) under the held controller outputs.
    #[inline(always)]
    fn derivative_n<const N: usize>(&self, ws: &mut PlantWs, x: &State, held: &Held, dx: &mut State) -> StageInfo {
        let mut rhs = [0.0; MAX_JOINTS];
        let (mut info, xc, f) = self.contact_n::<N>(ws, x, &mut rhs);
        // rhs = τ + α Kv (θ̇_ref − θ̇) + J_cᵀ f − C.
        let mut tau_ext = [0.0; MAX_JOINTS];
        if f != Vector3::zeros() {
            ws.fr.generalized_force_of(&xc, &f, &mut tau_ext[..N]);
        }
        for i in 0..N {
            let mut r = held.tau[i] + tau_ext[i] - rhs[i];
            if self.has_cont {
                r += self.kv_cont[i] * (held.qd_ref[i] - x[N + i]);
            }
            rhs[i] = r;
        }
        self.model.crba_n::<N>(&ws.fr, &mut ws.mm);
        if ldl_n::<N>(&mut ws.mm).is_err() {
            info.singular_inertia = true;
            for v in rhs.iter_mut().take(N) {
                *v = f64::NAN;
            }
        } else {
            ldl_solve_n::<N>(&ws.mm, &mut rhs[..N]);
        }
        // Constant-length copies (N is a compile-time size): no memcpy call.
        dx[..N].copy_from_slice(&x[N..2 * N]);
        dx[N..2 * N].copy_from_slice(&rhs[..N]);
        if let Some(wc) = self.sensor_rate_per_s {
            for r in 0..self.m {
                dx[2 * N + r] = wc * (info.task_force[r] - x[2 * N + r]);
            }
        }
        info
    }
}

/// Scratch space of one RK4 step.
#[derive(Debug, Clone)]
pub(crate) struct Rk4Ws {
    k1: State,
    k2: State,
    k3: State,
    k4: State,
    tmp: State,
}

impl Rk4Ws {
    pub(crate) fn new() -> Self {
        Self {
            k1: [0.0; MAX_STATE],
            k2: [0.0; MAX_STATE],
            k3: [0.0; MAX_STATE],
            k4: [0.0; MAX_STATE],
            tmp: [0.0; MAX_STATE],
        }
    }
}

/// One classical RK4 step of size h; returns the contact quantities at the step's start.
pub(crate) fn rk4_step(
    plant: &Plant,
    ws: &mut PlantWs,
    rk: &mut Rk4Ws,
    x: &mut State,
    held: &Held,
    h: f64,
) -> StageInfo {
    dispatch_n!(plant.n, N => rk4_step_n::<N>(plant, ws, rk, x, held, h))
}

#[inline(always)]
fn rk4_step_n<const N: usize>(
    plant: &Plant,
    ws: &mut PlantWs,
    rk: &mut Rk4Ws,
    x: &mut State,
    held: &Held,
    h: f64,
) -> StageInfo {
    // The joint states (2N, a compile-time count) and the sensor states are combined in
    // separate loops so that the first unrolls.
    let nx = plant.nx();
    let axpy = |out: &mut State, x: &State, k: &State, c: f64| {
        for i in 0..2 * N {
            out[i] = x[i] + c * k[i];
        }
        for i in 2 * N..nx {
            out[i] = x[i] + c * k[i];
        }
    };
    ws.new_step();
    let info = plant.derivative_n::<N>(ws, x, held, &mut rk.k1);
    axpy(&mut rk.tmp, x, &rk.k1, 0.5 * h);
    plant.derivative_n::<N>(ws, &rk.tmp, held, &mut rk.k2);
    axpy(&mut rk.tmp, x, &rk.k2, 0.5 * h);
    plant.derivative_n::<N>(ws, &rk.tmp, held, &mut rk.k3);
    axpy(&mut rk.tmp, x, &rk.k3, h);
    plant.derivative_n::<N>(ws, &rk.tmp, held, &mut rk.k4);
    let h6 = h / 6.0;
    for i in 0..nx {
        x[i] += h6 * (rk.k1[i] + 2.0 * (rk.k2[i] + rk.k3[i]) + rk.k4[i]);
    }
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

/// Workspace of the loop.
#[derive(Debug, Clone)]
pub(crate) struct LoopWs {
    pub plant: PlantWs,
    pub ctrl: CtrlWs,
    pub rk: Rk4Ws,
}

impl LoopWs {
    pub(crate) fn new() -> Self {
        Self {
            plant: PlantWs::new(),
            ctrl: CtrlWs::new(),
            rk: Rk4Ws::new(),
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
    pub(crate) fn control(&self, ws: &mut LoopWs, cmd: &dyn Commanded, t_k: f64, st: &mut LoopState) -> ControlOut {
        let n = self.plant.n;
        let f = self.measured_force(ws, &st.x);
        let x = st.x;
        self.ctrl
            .sample(&mut ws.ctrl, cmd, t_k, &x[..n], &x[n..2 * n], &f, &mut st.xh)
    }

    /// Integrates one controller period from t_k with the controller output `out` computed at
    /// t_k; afterwards `st` is the state at t_{k+1}. Returns the contact at t_k.
    ///
    /// The step loop is compiled twice, for the baseline target and with AVX2 enabled, and the
    /// AVX2 copy runs when the CPU has it: three-operand vector instructions remove most of the
    /// register copies of the 3-vector algebra. No fused multiply-add is enabled, and LLVM does
    /// not reassociate floating point, so both copies give bit-identical results.
    pub(crate) fn integrate_period(
        &self,
        ws: &mut LoopWs,
        t_k: f64,
        st: &mut LoopState,
        out: &ControlOut,
        log: &mut PeriodLog,
    ) -> StageInfo {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of
                // calling a function compiled with `target_feature(enable = "avx2")`.
                return dispatch_n!(self.plant.n, N => unsafe { self.integrate_period_avx2::<N>(ws, t_k, st, out, log) });
            }
        }
        dispatch_n!(self.plant.n, N => self.integrate_period_n::<N>(ws, t_k, st, out, log))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn integrate_period_avx2<const N: usize>(
        &self,
        ws: &mut LoopWs,
        t_k: f64,
        st: &mut LoopState,
        out: &ControlOut,
        log: &mut PeriodLog,
    ) -> StageInfo {
        self.integrate_period_n::<N>(ws, t_k, st, out, log)
    }

    #[inline(always)]
    fn integrate_period_n<const N: usize>(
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
        for s in 0..self.substeps {
            let held = if s < self.delay_steps { &st.held_prev } else { &out.held };
            let info = rk4_step_n::<N>(&self.plant, &mut ws.plant, &mut ws.rk, &mut st.x, held, self.h);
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
        st.held_prev = out.held;
        // substeps ≥ 1 is validated in the options, so the loop ran at least once.
        first.expect("at least one RK4 step per period")
    }

    /// The exact sampled map of one period (controller at t_k, then integration).
    pub(crate) fn period(&self, ws: &mut LoopWs, cmd: &dyn Commanded, t_k: f64, st: &mut LoopState) {
        let out = self.control(ws, cmd, t_k, st);
        let mut log = PeriodLog::default();
        self.integrate_period(ws, t_k, st, &out, &mut log);
    }
}
