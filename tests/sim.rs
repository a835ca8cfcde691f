//! Closed-loop contact simulation: dynamics against closed forms and a second algorithm, energy
//! conservation, the verdict classifier on constructed force records, the monodromy matrix, and
//! the UMN reproduction runs (printed with `--nocapture`).

use gaincert::kinematics::{Jacobian, TaskSpace, jacobian};
use gaincert::linalg::{SquareBuf, cholesky_in_place};
use gaincert::model::{Chain, Compensator, Gains, gains, robot_json, urdf};
use gaincert::sim::dynamics::{Frames, RigidBodyModel};
use gaincert::sim::monodromy::{BoundaryOptions, MonodromyOptions, monodromy, stability_boundary};
use gaincert::sim::verdict::{ForceRecord, VerdictOptions, classify, contact_losses_from_samples};
use gaincert::sim::{
    Environment, RunVerdict, SimOptions, SimSetup, VerdictReason, force_reduction, free_motion, simulate,
    step_estimate, sweep,
};
use gaincert::trajectory::CommandedPath;
use nalgebra::Vector3;
use proptest::prelude::*;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn repo_file(rel: &str) -> (PathBuf, String) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    (path, text)
}

fn umn_chain() -> Chain {
    let (p, t) = repo_file("specs/umn/robot.json");
    robot_json::load(&p, &t).unwrap()
}

fn umn_gains(chain: &Chain) -> Gains {
    let (p, t) = repo_file("specs/umn/gains.json");
    gains::load_json(&p, &t, chain).unwrap()
}

fn panda() -> Chain {
    let (p, t) = repo_file("specs/panda/panda.urdf");
    urdf::load(&p, &t, "panda_link0", "panda_hand_tcp", [0.0; 3]).unwrap()
}

// UMN chosen geometry and inertias (specs/umn/robot.json), written out for the closed forms.
const L1: f64 = 0.388;
const L2: f64 = 0.398;
const M1: f64 = 4.0;
const LC1: f64 = 0.26675;
const I1: f64 = 0.066648;
const ARM1: f64 = 0.05;
const M2: f64 = 2.7;
const LC2: f64 = 0.25059;
const I2: f64 = 0.056935;

/// The UMN commanded arc: radius 0.565 m about the base, end-point polar angle −30° → +30° at
/// 0.42 m/s, elbow q2 < 0, closed-form planar 2R inverse kinematics (r constant ⇒ q2 constant,
/// q1 = φ − atan2(l2 sin q2, l1 + l2 cos q2)).
struct UmnArc {
    radius_m: f64,
    speed_m_per_s: f64,
}

impl UmnArc {
    fn paper() -> Self {
        Self {
            radius_m: 0.565,
            speed_m_per_s: 0.42,
        }
    }
    fn phi_rate(&self) -> f64 {
        self.speed_m_per_s / self.radius_m
    }
}

impl CommandedPath for UmnArc {
    fn dof(&self) -> usize {
        2
    }
    fn t_start_s(&self) -> f64 {
        0.0
    }
    fn t_end_s(&self) -> f64 {
        (PI / 3.0) / self.phi_rate()
    }
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let s = t.clamp(0.0, self.t_end_s());
        let moving = (0.0..self.t_end_s()).contains(&t);
        let phi = -PI / 6.0 + self.phi_rate() * s;
        let r = self.radius_m;
        let q2 = -((r * r - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)).acos();
        q[0] = phi - (L2 * q2.sin()).atan2(L1 + L2 * q2.cos());
        q[1] = q2;
        qd[0] = if moving { self.phi_rate() } else { 0.0 };
        qd[1] = 0.0;
        qdd[0] = 0.0;
        qdd[1] = 0.0;
    }
}

fn umn_env() -> Environment {
    Environment {
        point_world_m: Vector3::new(0.53, 0.0, 0.0),
        normal_world: Vector3::new(-1.0, 0.0, 0.0),
        stiffness_n_per_m: 80_000.0,
        damping_n_s_per_m: 0.0,
        friction_coefficient: 0.4,
        friction_velocity_scale_m_per_s: 1e-3,
        contact_radius_m: 0.0,
        surface_velocity_world_m_per_s: Vector3::zeros(),
    }
}

fn umn_compensator() -> Compensator {
    Compensator::new(0.05, &[vec![1.0, 0.0]], 2).unwrap()
}

fn umn_options() -> SimOptions {
    SimOptions::paper(0.0068, 0.0001, [0.0; 3])
}

fn umn_setup<'a>(chain: &'a Chain, gains: &'a Gains, arc: &'a UmnArc, options: SimOptions) -> SimSetup<'a> {
    SimSetup::new(
        chain,
        gains,
        TaskSpace::PlanarXy,
        arc,
        umn_env(),
        umn_compensator(),
        options,
    )
    .unwrap()
}

// ---------------------------------------------------------------------------------------------
// Dynamics.

fn mass_matrix(model: &RigidBodyModel, q: &[f64]) -> SquareBuf {
    let mut fr = Frames::new();
    let mut m = SquareBuf::zeros(q.len());
    model.mass_matrix(q, &mut fr, &mut m);
    m
}

fn limits(chain: &Chain) -> Vec<(f64, f64)> {
    chain
        .joints
        .iter()
        .map(|j| j.limits.map_or((-PI, PI), |l| (l.lower, l.upper)))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// M(θ) is symmetric positive definite at random configurations of the UMN arm and the Panda.
    #[test]
    fn mass_matrix_is_symmetric_positive_definite(u in proptest::collection::vec(0.0f64..1.0, 7)) {
        for chain in [umn_chain(), panda()] {
            let model = RigidBodyModel::new(&chain, Vector3::zeros());
            let q: Vec<f64> = limits(&chain).iter().zip(&u).map(|((lo, hi), s)| lo + (hi - lo) * s).collect();
            let m = mass_matrix(&model, &q);
            for i in 0..q.len() {
                for j in 0..q.len() {
                    prop_assert!((m.a[i][j] - m.a[j][i]).abs() <= 1e-14 * (1.0 + m.a[i][i].abs()));
                }
            }
            let mut l = m;
            prop_assert!(cholesky_in_place(&mut l).is_ok(), "M not positive definite at {q:?}");
        }
    }
}

#[test]
fn planar_2r_inertia_and_bias_match_the_textbook_closed_forms() {
    let chain = umn_chain();
    let model = RigidBodyModel::new(&chain, Vector3::zeros());
    let mut fr = Frames::new();
    for (q, qd) in [
        ([0.3f64, -1.2], [0.7, -0.4]),
        ([-1.0, 2.0], [-1.5, 2.5]),
        ([0.0, 0.0], [1.0, 1.0]),
    ] {
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let m11 = I1 + ARM1 + M1 * LC1 * LC1 + I2 + M2 * (L1 * L1 + LC2 * LC2 + 2.0 * L1 * LC2 * c2);
        let m12 = I2 + M2 * (LC2 * LC2 + L1 * LC2 * c2);
        let m22 = I2 + M2 * LC2 * LC2;
        let m = mass_matrix(&model, &q);
        for (got, want) in [(m.a[0][0], m11), (m.a[0][1], m12), (m.a[1][0], m12), (m.a[1][1], m22)] {
            assert!((got - want).abs() < 1e-13, "M: {got} vs {want}");
        }
        let h = M2 * L1 * LC2 * s2;
        let c_want = [-h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]), h * qd[0] * qd[0]];
        let mut c = [0.0; 2];
        model.bias(&q, &qd, &mut fr, &mut c);
        for i in 0..2 {
            assert!((c[i] - c_want[i]).abs() < 1e-13, "C[{i}]: {} vs {}", c[i], c_want[i]);
        }
    }
}

#[test]
fn panda_rnea_equals_crba_times_acceleration_plus_bias_with_gravity() {
    let chain = panda();
    let model = RigidBodyModel::new(&chain, Vector3::new(0.0, 0.0, -9.81));
    let mut fr = Frames::new();
    let mut worst = 0.0f64;
    for k in 0..20 {
        let f = |i: usize, s: f64| ((k * 7 + i * 3) as f64 * s).sin();
        let q: Vec<f64> = (0..7).map(|i| 1.5 * f(i, 0.9)).collect();
        let qd: Vec<f64> = (0..7).map(|i| 2.0 * f(i, 1.7)).collect();
        let qdd: Vec<f64> = (0..7).map(|i| 5.0 * f(i, 2.3)).collect();
        let mut tau = [0.0; 7];
        model.rnea(&q, &qd, &qdd, &mut fr, &mut tau);
        let m = mass_matrix(&model, &q);
        let mut mq = [0.0; 7];
        m.mul_vec(&qdd, &mut mq);
        let mut c = [0.0; 7];
        model.bias(&q, &qd, &mut fr, &mut c);
        for i in 0..7 {
            let want = mq[i] + c[i];
            let err = (tau[i] - want).abs() / (1.0 + want.abs());
            worst = worst.max(err);
        }
        // Gravity is present: with θ̇ = θ̈ = 0 the RNEA torque is the (non-zero) gravity load.
        let mut g = [0.0; 7];
        model.rnea(&q, &[0.0; 7], &[0.0; 7], &mut fr, &mut g);
        assert!(
            g.iter().map(|v| v * v).sum::<f64>().sqrt() > 1.0,
            "gravity torques {g:?}"
        );
    }
    assert!(worst < 1e-12, "RNEA vs Mq̈ + C: worst relative error {worst:e}");
}

fn energy(model: &RigidBodyModel, q: &[f64], qd: &[f64]) -> f64 {
    let mut fr = Frames::new();
    model.update_frames(q, &mut fr);
    model.kinetic_energy(&mut fr, qd) + model.potential_energy(&fr)
}

#[test]
fn torque_free_motion_conserves_energy_over_two_seconds() {
    // RK4 at 0.1 ms, 20 000 steps, the simulator's own plant derivative.
    type Case = (Chain, Vector3<f64>, Vec<f64>, Vec<f64>);
    let cases: Vec<Case> = vec![
        (umn_chain(), Vector3::zeros(), vec![0.2, -1.4], vec![2.0, -3.0]),
        (
            panda(),
            Vector3::zeros(),
            vec![0.1, -0.4, 0.3, -2.0, 0.2, 1.6, 0.5],
            vec![0.8, -0.5, 1.0, 0.6, -1.2, 0.9, 2.0],
        ),
        (
            panda(),
            Vector3::new(0.0, 0.0, -9.81),
            vec![0.1, -0.4, 0.3, -2.0, 0.2, 1.6, 0.5],
            vec![0.3, 0.2, -0.4, 0.1, 0.5, -0.3, 0.6],
        ),
    ];
    for (chain, g, q0, qd0) in cases {
        let model = RigidBodyModel::new(&chain, g);
        let e0 = energy(&model, &q0, &qd0);
        let (q, qd) = free_motion(&model, &q0, &qd0, 1e-4, 20_000);
        let e1 = energy(&model, &q, &qd);
        let moved: f64 = q.iter().zip(&q0).map(|(a, b)| (a - b).abs()).sum();
        assert!(moved > 0.5, "the arm should move ({moved})");
        // With gravity E can be near zero: normalise by the kinetic-energy scale as well.
        let mut fr = Frames::new();
        model.update_frames(&q, &mut fr);
        let scale = e0.abs().max(model.kinetic_energy(&mut fr, &qd));
        let rel = (e1 - e0).abs() / scale;
        println!(
            "{}: gravity {:?}: E0 = {e0:.9} J, E(2 s) = {e1:.9} J, relative drift {rel:.2e}",
            chain.name,
            g.as_slice()
        );
        assert!(rel < 1e-6, "{}: energy drift {rel:e}", chain.name);
    }
}

// ---------------------------------------------------------------------------------------------
// Verdict classifier on constructed records.

struct Constructed {
    t: Vec<f64>,
    f: Vec<f64>,
    pen: Vec<f64>,
}

/// A record sampled at 6.8 ms over 1.4 s, commanded contact on [0.2, 1.2] s.
fn constructed(force: impl Fn(f64) -> f64) -> Constructed {
    let t: Vec<f64> = (0..=205).map(|k| k as f64 * 0.0068).collect();
    let f = t
        .iter()
        .map(|&t| if (0.2..=1.2).contains(&t) { force(t) } else { 0.0 })
        .collect();
    let pen = t
        .iter()
        .map(|&t| if (0.2..=1.2).contains(&t) { 0.01 } else { -0.01 })
        .collect();
    Constructed { t, f, pen }
}

fn judge(c: &Constructed) -> gaincert::sim::VerdictReport {
    let losses = contact_losses_from_samples(&c.f);
    let first = c.t.iter().zip(&c.f).find(|(_, f)| **f > 0.0).map(|(t, _)| *t);
    let rec = ForceRecord {
        t_s: &c.t,
        normal_force_n: &c.f,
        normal_force_max_n: &c.f,
        contact_losses: &losses,
        commanded_penetration_m: &c.pen,
        first_contact_s: first,
        max_joint_error_rad: 0.05,
        max_penetration_m: 0.001,
        fault: None,
    };
    classify(&rec, &VerdictOptions::default(), 0.2)
}

#[test]
fn verdict_classifies_constructed_records_of_each_kind() {
    let w = 2.0 * PI * 20.0;
    // Steady contact after an impact spike, on a curved (parabolic) force profile.
    let profile = |t: f64| 30.0 * (1.0 - ((t - 0.7) / 0.6).powi(2)) + 60.0 * (-(t - 0.2) / 0.02).exp();
    let rec = constructed(profile);
    let steady = judge(&rec);
    assert_eq!(
        (steady.verdict, steady.reason),
        (RunVerdict::Stable, VerdictReason::SteadyContact),
        "{steady:?}"
    );
    let m = steady.metrics;
    let peak = rec
        .t
        .iter()
        .filter(|t| (0.2..=0.4).contains(*t))
        .map(|&t| profile(t))
        .fold(0.0, f64::max);
    assert_eq!(m.impact_peak_force_n, Some(peak), "{m:?}");
    // Mean of the parabola over the window [0.4, 1.1]: exact integral.
    let (a, b) = (0.4f64, 1.1f64);
    let mean_exact = 30.0 - 30.0 / 0.36 * (((b - 0.7).powi(3) - (a - 0.7).powi(3)) / 3.0) / (b - a);
    assert!(
        (m.mean_steady_normal_force_n.unwrap() - mean_exact).abs() < 0.3,
        "{m:?} vs {mean_exact}"
    );

    let decaying = judge(&constructed(|t| 30.0 + 20.0 * (-3.0 * (t - 0.2)).exp() * (w * t).sin()));
    assert_eq!(
        (decaying.verdict, decaying.reason),
        (RunVerdict::Stable, VerdictReason::DecayingOscillation),
        "{decaying:?}"
    );
    assert!(decaying.metrics.envelope_growth_rate_per_s.unwrap() < -1.0);

    let growing = judge(&constructed(|t| 30.0 + 0.5 * (3.0 * (t - 0.2)).exp() * (w * t).sin()));
    assert_eq!(
        (growing.verdict, growing.reason),
        (RunVerdict::Unstable, VerdictReason::GrowingOscillation),
        "{growing:?}"
    );
    let rate = growing.metrics.envelope_growth_rate_per_s.unwrap();
    assert!((rate - 3.0).abs() < 1.0, "fitted growth rate {rate} vs 3 /s");

    let chatter = judge(&constructed(|t| (30.0 + 40.0 * (2.0 * PI * 15.0 * t).sin()).max(0.0)));
    assert_eq!(
        (chatter.verdict, chatter.reason),
        (RunVerdict::Unstable, VerdictReason::ContactLoss),
        "{chatter:?}"
    );
    assert!(chatter.metrics.contact_losses_after_transient >= 5);

    let mut nan = constructed(|_| 30.0);
    nan.f[150] = f64::NAN;
    let divergent = judge(&nan);
    assert_eq!(
        (divergent.verdict, divergent.reason),
        (RunVerdict::Unstable, VerdictReason::Divergent)
    );

    let none = judge(&constructed(|_| 0.0));
    assert_eq!(
        (none.verdict, none.reason),
        (RunVerdict::Inconclusive, VerdictReason::NoContact)
    );
}

// ---------------------------------------------------------------------------------------------
// Setup validation.

#[test]
fn setup_rejects_mismatched_parts() {
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let bad_dir = Compensator::new(0.05, &[vec![1.0, 0.0, 0.0]], 3).unwrap();
    assert!(
        SimSetup::new(
            &chain,
            &gains,
            TaskSpace::PlanarXy,
            &arc,
            umn_env(),
            bad_dir,
            umn_options()
        )
        .is_err()
    );
    let mut env = umn_env();
    env.stiffness_n_per_m = -1.0;
    assert!(
        SimSetup::new(
            &chain,
            &gains,
            TaskSpace::PlanarXy,
            &arc,
            env,
            umn_compensator(),
            umn_options()
        )
        .is_err()
    );
    let mut o = umn_options();
    o.integration_step_s = 0.00015;
    let e = SimSetup::new(
        &chain,
        &gains,
        TaskSpace::PlanarXy,
        &arc,
        umn_env(),
        umn_compensator(),
        o,
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("simulation.controller_period_s"), "{e}");
    assert!(Compensator::new(0.0, &[vec![1.0, 0.0]], 2).is_err());
}

// ---------------------------------------------------------------------------------------------
// Monodromy.

#[test]
fn monodromy_is_consistent_across_steps_and_predicts_perturbation_growth() {
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let setup = umn_setup(&chain, &gains, &arc, umn_options());
    let opts = MonodromyOptions::default();
    // H0 = 0: the compensator state is decoupled, x_{k+1} = e^{−T/τ_h} x_k, so e^{−T/τ_h} is an
    // exact eigenvalue of the sampled map.
    let m0 = monodromy(&setup, 0.0, &opts).unwrap();
    let zoh = (-0.0068f64 / 0.05).exp();
    let nearest = m0
        .eigenvalues
        .iter()
        .map(|e| (e[0] - zoh).hypot(e[1]))
        .fold(f64::INFINITY, f64::min);
    assert!(
        nearest < 1e-8,
        "eigenvalue e^(-T/τ_h) = {zoh} missing: {:?}",
        m0.eigenvalues
    );
    let m = monodromy(&setup, 0.0003, &opts).unwrap();
    println!(
        "monodromy H0 = 0.0003 at t* = {:.4} s: ρ = {:.6} (check step: {:.6}), ‖A1 − A2‖/‖A1‖ = {:.2e}, f_n = {:.2} N, residual {:.1e}",
        m.freeze_time_s,
        m.spectral_radius,
        m.spectral_radius_check,
        m.fd_relative_difference,
        m.normal_force_n,
        m.fixed_point_residual
    );
    assert!(m.fd_relative_difference < 1e-5, "{}", m.fd_relative_difference);
    assert!((m.spectral_radius - m.spectral_radius_check).abs() < 1e-6);
    assert!(m.normal_force_n > 1.0);
    assert_eq!(m.state_labels.len(), 7, "{:?}", m.state_labels);
}

// ---------------------------------------------------------------------------------------------
// The UMN reproduction.

/// The quasi-static compliance of the contact direction at the commanded configuration of time
/// t, computed from the kinematics alone: S_eff = nᵀ S n + μ nᵀ S t̂_f with S = J Kp⁻¹ Jᵀ, n the
/// wall normal and t̂_f the direction of the friction force on the robot (against the commanded
/// sliding velocity). From the robot's static balance x − x_ref = S f_wall, the wall spring
/// f_n = k_e δ and the compensator Δx = H0 f_n along the normal:
/// f_n (1/k_e + H0 + S_eff) = δ_d, so the force reduction is H0 / (S_eff + 1/k_e + H0).
fn s_eff(chain: &Chain, gains: &Gains, arc: &UmnArc, t: f64, mu: f64) -> f64 {
    let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    arc.eval(t, &mut q, &mut qd, &mut qdd);
    let mut j = Jacobian::default();
    jacobian(chain, &q, &mut j);
    let s = |r: usize, c: usize| {
        (0..2)
            .map(|i| j.lin[i][r] * j.lin[i][c] / gains.kp_nm_per_rad[i])
            .sum::<f64>()
    };
    let v = j.lin[0] * qd[0] + j.lin[1] * qd[1];
    let (n, tf) = ([-1.0, 0.0], [0.0, -v.y.signum()]);
    let quad = |a: [f64; 2], b: [f64; 2]| {
        (0..2)
            .map(|r| (0..2).map(|c| a[r] * s(r, c) * b[c]).sum::<f64>())
            .sum::<f64>()
    };
    quad(n, n) + mu * quad(n, tf)
}

/// Quasi-static mean normal force over a window: f(t) = δ_d(t) / (S_eff(t) + 1/k_e + H0)
/// averaged over the controller samples of the window (from kinematics alone).
fn static_mean_force(chain: &Chain, gains: &Gains, arc: &UmnArc, window: [f64; 2], h0: f64, mu: f64) -> f64 {
    let (mut sum, mut count) = (0.0, 0);
    let mut k = 0;
    loop {
        let t = k as f64 * 0.0068;
        k += 1;
        if t > window[1] {
            break;
        }
        if t < window[0] {
            continue;
        }
        let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        arc.eval(t, &mut q, &mut qd, &mut qdd);
        let tip = gaincert::kinematics::tip_position(chain, &q);
        let delta = tip.x - 0.53;
        sum += delta / (s_eff(chain, gains, arc, t, mu) + 1.0 / 80_000.0 + h0);
        count += 1;
    }
    sum / count as f64
}

#[test]
fn umn_reproduction_runs() {
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let h0s = [0.0, 0.0003, 0.0005, 0.0015];
    let paper = ["stable", "stable", "stable", "unstable"];
    // Modelling options that may change verdicts: the paper as written, then each switched off.
    type Variant = (&'static str, fn(&mut SimOptions, &mut Environment));
    let variants: [Variant; 6] = [
        ("paper as written", |_, _| {}),
        ("without Kv Δθ̇", |o, _| o.include_kv_dtheta_dot = false),
        ("without sensor filter", |o, _| o.sensor_lowpass_hz = None),
        ("without J̇ term", |o, _| o.include_jdot_term = false),
        ("without friction", |_, e| e.friction_coefficient = 0.0),
        ("Kv continuous", |o, _| o.kv_continuous_fraction = 1.0),
    ];
    let mut checked = 0;
    for (name, f) in variants {
        let mut o = umn_options();
        let mut env = umn_env();
        f(&mut o, &mut env);
        let setup = SimSetup::new(&chain, &gains, TaskSpace::PlanarXy, &arc, env, umn_compensator(), o).unwrap();
        let runs: Vec<_> = h0s.iter().map(|&h| simulate(&setup, h)).collect();
        let base = &runs[0];
        println!("== {name}");
        let Some(w) = base.metrics().steady_window_s else {
            println!("   H0 = 0: {:?}", base.report);
            continue;
        };
        let mu = env.friction_coefficient;
        let f0_static = static_mean_force(&chain, &gains, &arc, w, 0.0, mu);
        println!("   steady window [{:.3}, {:.3}] s", w[0], w[1]);
        let mut reductions = Vec::new();
        println!(
            "   H0 (m/N) | mean f_n (N) | quasi-static f_n | reduction | quasi-static | impact peak | losses | growth | verdict (paper)"
        );
        for ((run, &h0), p) in runs.iter().zip(&h0s).zip(paper) {
            let m = run.metrics();
            let red = force_reduction(base, run).unwrap();
            let fs = static_mean_force(&chain, &gains, &arc, w, h0, mu);
            let red_static = 1.0 - fs / f0_static;
            println!(
                "   {h0:.4} | {:.3} | {fs:.3} | {:.1} % | {:.1} % | {:.1} | {} | {:.3} | {:?} ({p}) — {}",
                m.mean_steady_normal_force_n.unwrap_or(f64::NAN),
                100.0 * red,
                100.0 * red_static,
                m.impact_peak_force_n.unwrap_or(f64::NAN),
                m.contact_losses_after_transient,
                m.envelope_growth_ratio.unwrap_or(f64::NAN),
                run.verdict(),
                run.report.explanation
            );
            for w in &run.warnings {
                println!("     warning: {w}");
            }
            if h0 == 0.0 {
                assert!(run.warnings.is_empty(), "{:?}", run.warnings);
            }
            reductions.push(red);
        }
        // The mean steady force falls as H0 grows, stable or not.
        assert!(
            reductions.windows(2).all(|p| p[1] > p[0]),
            "{name}: reductions {reductions:?}"
        );
        if name == "paper as written" {
            assert_eq!(base.verdict(), RunVerdict::Stable, "{:?}", base.report);
        }
        checked += 1;
    }
    assert_eq!(checked, 6, "every variant must have a steady window at H0 = 0");
}

#[test]
fn umn_stability_boundary() {
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let setup = umn_setup(&chain, &gains, &arc, umn_options());
    // The certified H0 by eq. 19 is inf σmin(S) over the arc; use a dense sample of it here.
    let mut inf = f64::INFINITY;
    for k in 0..=2000 {
        let t = arc.t_end_s() * k as f64 / 2000.0;
        let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        arc.eval(t, &mut q, &mut qd, &mut qdd);
        let mut j = Jacobian::default();
        jacobian(&chain, &q, &mut j);
        let s = nalgebra::Matrix2::from_fn(|r, c| {
            (0..2)
                .map(|i| j.lin[i][r] * j.lin[i][c] / gains.kp_nm_per_rad[i])
                .sum::<f64>()
        });
        inf = inf.min(s.symmetric_eigenvalues().min());
    }
    let b = stability_boundary(&setup, inf, &BoundaryOptions::with_upper(2.0 * inf)).unwrap();
    println!("inf σmin(S) = {inf:.6} m/N (eq. 19 certified H0)");
    println!("simulation boundary: {:?}", b.simulation);
    println!(
        "spectral boundary: {:?} at t* = {:.4} s, ρ at bracket {:?}",
        b.spectral, b.freeze_time_s, b.spectral_radius_at_bracket
    );
    println!(
        "conservatism (certified / boundary): simulation {:?}, spectral {:?}",
        b.conservatism_simulation, b.conservatism_spectral
    );
    let (lo, hi) = (
        b.spectral.stable_h0_m_per_n.unwrap(),
        b.spectral.unstable_h0_m_per_n.unwrap(),
    );
    let [r_lo, r_hi] = b.spectral_radius_at_bracket;
    assert!(r_lo.unwrap() <= 1.0 && r_hi.unwrap() > 1.0 && hi - lo <= 1e-3 * hi + 1e-15);
    // The same analysis without the Kv Δθ̇ term (the option that changes the paper's verdicts).
    let mut o = umn_options();
    o.include_kv_dtheta_dot = false;
    let s2 = SimSetup::new(
        &chain,
        &gains,
        TaskSpace::PlanarXy,
        &arc,
        umn_env(),
        umn_compensator(),
        o,
    )
    .unwrap();
    let b2 = stability_boundary(&s2, inf, &BoundaryOptions::with_upper(2.0 * inf)).unwrap();
    println!(
        "without Kv Δθ̇: simulation boundary {:?}, spectral boundary {:?} at t* = {:.4} s, conservatism {:?} / {:?}",
        b2.simulation, b2.spectral, b2.freeze_time_s, b2.conservatism_simulation, b2.conservatism_spectral
    );
    for (t, br) in &b2.spectral_per_freeze_time {
        println!("   t* = {t:.4} s: {:?}", br.estimate_m_per_n());
    }
    // Both ends of the simulation bracket must have the verdicts the bracket claims.
    if let (Some(s), Some(u)) = (b.simulation.stable_h0_m_per_n, b.simulation.unstable_h0_m_per_n) {
        assert_ne!(simulate(&setup, s).verdict(), RunVerdict::Unstable);
        assert_eq!(simulate(&setup, u).verdict(), RunVerdict::Unstable);
    }
}

/// The step estimate's path part (inverse masses, commanded penetration) is the setup's own
/// for a wall of the same geometry, as in a k_e sweep, and is recomputed for another geometry.
#[test]
fn step_estimate_reuses_the_path_part_only_for_the_same_wall_geometry() {
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let setup = umn_setup(&chain, &gains, &arc, umn_options());
    let base = step_estimate(&setup, setup.environment());
    assert!(base.max_inverse_mass_normal_per_kg > 0.0 && base.max_commanded_penetration_m > 0.0);
    // Only k_e changes: the same inverse masses and ω_max = √(k_e λ_n) ∝ √k_e (no damping).
    let mut env = umn_env();
    env.stiffness_n_per_m = 20_000.0;
    let soft = step_estimate(&setup, &env);
    assert_eq!(soft.max_inverse_mass_normal_per_kg, base.max_inverse_mass_normal_per_kg);
    assert_eq!(soft.max_commanded_penetration_m, base.max_commanded_penetration_m);
    assert!((soft.omega_max_rad_per_s / base.omega_max_rad_per_s - 0.5).abs() < 1e-14);
    // The wall moved 1 cm along its normal (−x): every commanded penetration is 1 cm smaller,
    // which a stale path part would miss; and it equals a setup built on that wall.
    env.point_world_m.x += 0.01;
    let moved = step_estimate(&setup, &env);
    assert!((base.max_commanded_penetration_m - moved.max_commanded_penetration_m - 0.01).abs() < 1e-12);
    let opts = umn_options();
    let own = SimSetup::new(&chain, &gains, TaskSpace::PlanarXy, &arc, env, umn_compensator(), opts).unwrap();
    assert_eq!(step_estimate(&own, &env), moved);
}

#[test]
fn sweep_is_ordered_and_matches_single_runs() {
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let setup = umn_setup(&chain, &gains, &arc, umn_options());
    let h0s = [0.0, 0.0005, 0.0015];
    let kes = [40_000.0, 80_000.0];
    let pts = sweep(&setup, &h0s, &kes).unwrap();
    assert_eq!(pts.len(), 6);
    for (i, p) in pts.iter().enumerate() {
        assert_eq!((p.stiffness_n_per_m, p.h0_m_per_n), (kes[i / 3], h0s[i % 3]));
    }
    let single = simulate(&setup, 0.0005);
    assert_eq!(
        pts[4].report, single.report,
        "the sweep's k_e = 80000 run must equal the single run bit for bit"
    );
    assert!(sweep(&setup, &[-1.0], &kes).is_err());
}

#[test]
fn every_modelling_option_runs_and_the_delay_memory_enters_the_monodromy_state() {
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let mut o = umn_options();
    o.torque_delay_s = 0.0034;
    o.kv_continuous_fraction = 0.5;
    o.jacobian_at = gaincert::sim::JacobianAt::Desired;
    o.model_mismatch_m = 0.9;
    o.model_mismatch_c = 1.1;
    let mut env = umn_env();
    env.contact_radius_m = 0.01;
    env.damping_n_s_per_m = 50.0;
    // The sphere's surface, not its centre, touches the wall: move the wall out by r.
    env.point_world_m.x += 0.01;
    let setup = SimSetup::new(&chain, &gains, TaskSpace::PlanarXy, &arc, env, umn_compensator(), o).unwrap();
    let run = simulate(&setup, 0.0001);
    assert!(run.series.normal_force_n.iter().all(|f| f.is_finite()));
    assert!(run.metrics().first_contact_s.is_some(), "{:?}", run.report);
    println!("all options on, H0 = 0.0001: {:?}", run.report);
    let m = monodromy(&setup, 0.0001, &MonodromyOptions::default()).unwrap();
    // q, q̇ (2 + 2), sensor (2), compensator (1), held τ (2) and held θ̇_ref (2).
    assert_eq!(m.state_labels.len(), 11, "{:?}", m.state_labels);
    assert!(m.fd_relative_difference < 1e-5, "{}", m.fd_relative_difference);
    // A delay of a whole period is accepted, more is not.
    let mut o2 = umn_options();
    o2.torque_delay_s = 0.0068;
    assert!(
        SimSetup::new(
            &chain,
            &gains,
            TaskSpace::PlanarXy,
            &arc,
            umn_env(),
            umn_compensator(),
            o2
        )
        .is_ok()
    );
    o2.torque_delay_s = 0.0069;
    assert!(
        SimSetup::new(
            &chain,
            &gains,
            TaskSpace::PlanarXy,
            &arc,
            umn_env(),
            umn_compensator(),
            o2
        )
        .is_err()
    );
}

/// The steady-sliding start begins on the sliding motion, pushed into the wall by
/// `SLIDING_START_PUSH_FRACTION` of its compression: at a sample where the impact run has
/// settled (0.27 s after the impact) its first normal force is (1 + push) × the impact run's at
/// that sample (1 %: the wall force is linear in the tip's penetration, so only the push's
/// second-order term and what is left of the impact transient differ), although the commanded
/// tip still moves into the wall at about 0.08 m/s there (the damping of that motion is part of
/// the force, which a frozen, quasi-static start leaves out); at H0 = 0 it continues the impact
/// run once the push has decayed, and it finds the instability of H0 = 0.0003 without an impact
/// to excite it.
#[test]
fn sliding_start_begins_on_the_sliding_equilibrium() {
    use gaincert::settings::SLIDING_START_PUSH_FRACTION as PUSH;
    use gaincert::sim::{Start, simulate_with};
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let setup = umn_setup(&chain, &gains, &arc, umn_options());
    let at_s = 74.0 * 0.0068; // a controller sample, 0.27 s after the impact
    for h0 in [0.0, 5e-5] {
        let run = simulate_with(&setup, 80_000.0, h0, Start::sliding_at(at_s));
        let s = &run.series;
        let t0 = s.t_s[0];
        assert!((t0 - at_s).abs() < 1e-9, "starts at {t0}");
        assert!(run.warnings.is_empty(), "{:?}", run.warnings);
        assert_eq!(run.verdict(), RunVerdict::Stable, "H0 {h0}: {:?}", run.report);
        let impact = simulate_with(&setup, 80_000.0, h0, Start::Impact);
        let k = impact.series.t_s.iter().position(|t| (t - t0).abs() < 1e-9).unwrap();
        let (f0, settled) = (s.normal_force_n[0], (1.0 + PUSH) * impact.series.normal_force_n[k]);
        assert!(
            (f0 - settled).abs() < 0.01 * settled,
            "H0 {h0}: {f0} N vs (1 + push) × the impact run's {settled} N"
        );
    }
    let impact = simulate_with(&setup, 80_000.0, 0.0, Start::Impact);
    let sliding = simulate_with(&setup, 80_000.0, 0.0, Start::sliding_at(at_s));
    // At a sample late in the steady contact (t = 1.0064 s), the same force.
    let at = |r: &gaincert::sim::SimRun| {
        let k = r
            .series
            .t_s
            .iter()
            .position(|t| (t - 148.0 * 0.0068).abs() < 1e-9)
            .unwrap();
        r.series.normal_force_n[k]
    };
    let (fi, fs) = (at(&impact), at(&sliding));
    assert!(fi > 10.0 && (fi - fs).abs() < 1e-3 * fi, "{fi} vs {fs}");
    let unstable = simulate_with(&setup, 80_000.0, 3e-4, Start::sliding_at(at_s));
    assert_eq!(unstable.verdict(), RunVerdict::Unstable, "{:?}", unstable.report);
}

/// The free-motion check's ρ at a frozen configuration equals the exact zero-order-hold
/// discretisation of the linearised arm under PD (at rest C = 0, no gravity):
/// Φ = [[I, T I], [0, I]], Γ = [[T²/2 M⁻¹], [T M⁻¹]], A = Φ − Γ [Kp Kv], next to the decoupled
/// compensator mode e^{−T/τ_h} (H0 = 0 leaves it undriven): M from CRBA, eigenvalues by
/// nalgebra's Schur form, not the simulator's map or faer.
#[test]
fn free_motion_radius_is_the_discretised_pd_loop() {
    let chain = umn_chain();
    let gains = umn_gains(&chain);
    let arc = UmnArc::paper();
    let setup = umn_setup(&chain, &gains, &arc, umn_options());
    let (t, rho) = gaincert::sim::monodromy::free_motion_radius(&setup, 0.0, &MonodromyOptions::default()).unwrap();
    assert_eq!(t, 0.0);
    let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    arc.eval(0.0, &mut q, &mut qd, &mut qdd);
    let model = RigidBodyModel::new(&chain, Vector3::zeros());
    let m = mass_matrix(&model, &q);
    let m = nalgebra::Matrix2::from_fn(|i, j| m.a[i][j]);
    let minv = m.try_inverse().unwrap();
    let period = 0.0068;
    let kp = nalgebra::Matrix2::from_diagonal(&nalgebra::Vector2::new(gains.kp_nm_per_rad[0], gains.kp_nm_per_rad[1]));
    let kv = nalgebra::Matrix2::from_diagonal(&nalgebra::Vector2::new(
        gains.kv_nm_s_per_rad[0],
        gains.kv_nm_s_per_rad[1],
    ));
    let mut a = nalgebra::Matrix4::<f64>::identity();
    a.fixed_view_mut::<2, 2>(0, 2)
        .copy_from(&(nalgebra::Matrix2::identity() * period));
    let g_pos = minv * (0.5 * period * period);
    let g_vel = minv * period;
    let mut gk = nalgebra::Matrix4::<f64>::zeros();
    gk.fixed_view_mut::<2, 2>(0, 0).copy_from(&(g_pos * kp));
    gk.fixed_view_mut::<2, 2>(0, 2).copy_from(&(g_pos * kv));
    gk.fixed_view_mut::<2, 2>(2, 0).copy_from(&(g_vel * kp));
    gk.fixed_view_mut::<2, 2>(2, 2).copy_from(&(g_vel * kv));
    let pd = (a - gk)
        .complex_eigenvalues()
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max);
    let expect = pd.max((-period / umn_compensator().tau_h_s).exp());
    assert!(
        (rho - expect).abs() < 1e-6,
        "ρ {rho} vs exact ZOH {expect} (PD part {pd})"
    );
}
