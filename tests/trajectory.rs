//! Trajectory module: splines, the velocity bound, file loaders, Cartesian primitives and IK.

use gaincert::input::{InputError, InputLog};
use gaincert::kinematics::ik::{Elbow, Planar2R, solve_dls};
use gaincert::kinematics::{Jacobian, TaskSpace, jacobian, tip_position};
use gaincert::model::{Chain, robot_json, urdf};
use gaincert::trajectory::{
    JointTrajectory, TrajectoryDto, build, build_for_study, load_file, parse_csv, parse_ros_yaml,
};
use nalgebra::Vector3;
use proptest::prelude::*;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/trajectories")
        .join(name)
}

fn umn() -> Chain {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/umn/robot.json");
    robot_json::load(&p, &std::fs::read_to_string(&p).unwrap()).unwrap()
}

fn panda() -> Chain {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/panda/panda.urdf");
    urdf::load(
        &p,
        &std::fs::read_to_string(&p).unwrap(),
        "panda_link0",
        "panda_hand_tcp",
        [0.0, 0.0, 0.0],
    )
    .unwrap()
}

fn names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("j{i}")).collect()
}

/// q, q̇, q̈ of one joint at t.
fn eval1(tr: &JointTrajectory, t: f64, j: usize) -> [f64; 3] {
    let n = tr.dof();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    tr.eval(t, &mut q, &mut qd, &mut qdd);
    [q[j], qd[j], qdd[j]]
}

/// Polynomial Σ a_k t^k and its first two derivatives.
fn poly(a: &[f64], t: f64) -> [f64; 3] {
    let mut r = [0.0; 3];
    for (k, &c) in a.iter().enumerate() {
        let k_i = k as i32;
        r[0] += c * t.powi(k_i);
        if k >= 1 {
            r[1] += k as f64 * c * t.powi(k_i - 1);
        }
        if k >= 2 {
            r[2] += (k * (k - 1)) as f64 * c * t.powi(k_i - 2);
        }
    }
    r
}

// ---------------------------------------------------------------------------------------------
// Splines
// ---------------------------------------------------------------------------------------------

const TIMES: [f64; 6] = [0.2, 0.5, 0.9, 1.0, 1.6, 2.3];

#[test]
fn natural_cubic_reproduces_a_linear_function() {
    let pos: Vec<Vec<f64>> = TIMES.iter().map(|&t| vec![1.5 - 0.7 * t, 0.3 * t]).collect();
    let tr = JointTrajectory::natural_cubic(names(2), &TIMES, &pos).unwrap();
    for i in 0..=200 {
        let t = 0.2 + 2.1 * i as f64 / 200.0;
        let [q, qd, qdd] = eval1(&tr, t, 0);
        assert!((q - (1.5 - 0.7 * t)).abs() < 1e-14, "t {t}: {q}");
        assert!((qd + 0.7).abs() < 1e-13 && qdd.abs() < 1e-12, "t {t}: {qd} {qdd}");
    }
    assert_eq!(tr.knots_s(), &TIMES);
    assert_eq!(tr.scheme(), "natural cubic spline through 6 knots");
}

#[test]
fn natural_cubic_is_continuous_in_q_qd_qdd_across_knots() {
    let pos: Vec<Vec<f64>> = TIMES.iter().map(|&t: &f64| vec![(2.0 * t).sin()]).collect();
    let tr = JointTrajectory::natural_cubic(names(1), &TIMES, &pos).unwrap();
    // One-sided limits by evaluating δ either side: jumps would show as O(1) differences,
    // continuity leaves O(δ · next derivative) ≤ δ · 1e3 here.
    let delta = 1e-9;
    for (k, &tk) in TIMES.iter().enumerate().skip(1).take(TIMES.len() - 2) {
        let l = eval1(&tr, tk - delta, 0);
        let r = eval1(&tr, tk + delta, 0);
        for d in 0..3 {
            assert!(
                (l[d] - r[d]).abs() < 1e-6,
                "knot {k} derivative {d}: {} vs {}",
                l[d],
                r[d]
            );
        }
        assert!((eval1(&tr, tk, 0)[0] - pos[k][0]).abs() < 1e-15);
    }
    // Natural end conditions.
    assert!(eval1(&tr, TIMES[0], 0)[2].abs() < 1e-12);
    assert!(eval1(&tr, TIMES[5], 0)[2].abs() < 1e-12);
}

#[test]
fn clamped_cubic_reproduces_any_cubic() {
    let a = [0.3, -1.2, 2.5, -0.8];
    let pos: Vec<Vec<f64>> = TIMES.iter().map(|&t| vec![poly(&a, t)[0]]).collect();
    let v0 = poly(&a, TIMES[0])[1];
    let v1 = poly(&a, TIMES[5])[1];
    let tr = JointTrajectory::clamped_cubic(names(1), &TIMES, &pos, &[v0], &[v1]).unwrap();
    for i in 0..=300 {
        let t = 0.2 + 2.1 * i as f64 / 300.0;
        let got = eval1(&tr, t, 0);
        let want = poly(&a, t);
        for d in 0..3 {
            assert!(
                (got[d] - want[d]).abs() < 1e-11 * (1.0 + want[d].abs()),
                "t {t} d {d}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn clamped_cubic_with_wrong_end_slopes_does_not_reproduce_the_cubic() {
    // The exactness above depends on the end slopes: with a wrong one it must fail.
    let a = [0.3, -1.2, 2.5, -0.8];
    let pos: Vec<Vec<f64>> = TIMES.iter().map(|&t| vec![poly(&a, t)[0]]).collect();
    let v1 = poly(&a, TIMES[5])[1];
    let tr = JointTrajectory::clamped_cubic(names(1), &TIMES, &pos, &[0.0], &[v1]).unwrap();
    let t = 0.35;
    assert!((eval1(&tr, t, 0)[0] - poly(&a, t)[0]).abs() > 1e-4);
}

#[test]
fn cubic_hermite_reproduces_a_cubic_and_quintic_hermite_a_quintic() {
    let a3 = [0.1, 0.4, -0.9, 0.7];
    let a5 = [0.1, 0.4, -0.9, 0.7, -0.25, 0.06];
    let rows = |a: &[f64], d: usize| -> Vec<Vec<f64>> { TIMES.iter().map(|&t| vec![poly(a, t)[d]]).collect() };
    let cubic = JointTrajectory::cubic_hermite(names(1), &TIMES, &rows(&a3, 0), &rows(&a3, 1)).unwrap();
    let quintic =
        JointTrajectory::quintic_hermite(names(1), &TIMES, &rows(&a5, 0), &rows(&a5, 1), &rows(&a5, 2)).unwrap();
    // Quintic Hermite is exact for degree 5 but the cubic Hermite is not: a control.
    let cubic_on_quintic = JointTrajectory::cubic_hermite(names(1), &TIMES, &rows(&a5, 0), &rows(&a5, 1)).unwrap();
    let mut control_err: f64 = 0.0;
    for i in 0..=300 {
        let t = 0.2 + 2.1 * i as f64 / 300.0;
        for (tr, a) in [(&cubic, &a3[..]), (&quintic, &a5[..])] {
            let got = eval1(tr, t, 0);
            let want = poly(a, t);
            for d in 0..3 {
                assert!(
                    (got[d] - want[d]).abs() < 1e-11 * (1.0 + want[d].abs()),
                    "t {t} d {d}: {got:?} vs {want:?}"
                );
            }
        }
        control_err = control_err.max((eval1(&cubic_on_quintic, t, 0)[0] - poly(&a5, t)[0]).abs());
    }
    assert!(control_err > 1e-5, "{control_err}");
}

#[test]
fn piecewise_linear_interpolates_linearly() {
    let tr = JointTrajectory::piecewise_linear(names(1), &[0.0, 1.0, 3.0], &[vec![0.0], vec![2.0], vec![1.0]]).unwrap();
    assert!((eval1(&tr, 0.25, 0)[0] - 0.5).abs() < 1e-15);
    assert!((eval1(&tr, 2.0, 0)[0] - 1.5).abs() < 1e-15);
    assert!((eval1(&tr, 2.0, 0)[1] + 0.5).abs() < 1e-15);
    // Clamping outside the domain.
    assert_eq!(eval1(&tr, -5.0, 0)[0], 0.0);
    assert_eq!(eval1(&tr, 50.0, 0)[0], 1.0);
}

#[test]
fn eval_derivatives_agree_with_central_differences() {
    let t = [0.0, 0.4, 0.7, 1.5, 2.0];
    let pos: Vec<Vec<f64>> = t.iter().map(|&x: &f64| vec![x.cos(), x * x * x - x]).collect();
    let vel: Vec<Vec<f64>> = t.iter().map(|&x: &f64| vec![-x.sin(), 3.0 * x * x - 1.0]).collect();
    let acc: Vec<Vec<f64>> = t.iter().map(|&x: &f64| vec![-x.cos(), 6.0 * x]).collect();
    let trs = [
        JointTrajectory::natural_cubic(names(2), &t, &pos).unwrap(),
        JointTrajectory::quintic_hermite(names(2), &t, &pos, &vel, &acc).unwrap(),
        JointTrajectory::clamped_cubic(names(2), &t, &pos, &vel[0], &vel[4]).unwrap(),
    ];
    let h = 1e-5;
    for tr in &trs {
        for i in 0..200 {
            let tt = 0.013 + 1.97 * i as f64 / 200.0;
            // Stay h away from knots, where q̈ (cubic) or q''' may jump.
            if t.iter().any(|&k| (k - tt).abs() < 2.0 * h) {
                continue;
            }
            for j in 0..2 {
                let [_, qd, qdd] = eval1(tr, tt, j);
                let (qp, qm) = (eval1(tr, tt + h, j), eval1(tr, tt - h, j));
                let fd_v = (qp[0] - qm[0]) / (2.0 * h);
                let fd_a = (qp[1] - qm[1]) / (2.0 * h);
                // Truncation h²/6·q''' (|q'''| < 1e3 here) plus rounding ε/h.
                assert!(
                    (fd_v - qd).abs() < 1e-6,
                    "{}: t {tt} j {j}: {fd_v} vs {qd}",
                    tr.scheme()
                );
                assert!(
                    (fd_a - qdd).abs() < 1e-5,
                    "{}: t {tt} j {j}: {fd_a} vs {qdd}",
                    tr.scheme()
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Velocity bound
// ---------------------------------------------------------------------------------------------

fn random_trajectory() -> impl Strategy<Value = JointTrajectory> {
    (2usize..8, any::<bool>()).prop_flat_map(|(n, quintic)| {
        (
            prop::collection::vec(0.1f64..1.0, n - 1),
            prop::collection::vec(prop::collection::vec(-2.0f64..2.0, 3), n),
            Just(quintic),
        )
            .prop_map(|(dts, vals, quintic)| {
                let mut t = vec![-0.3];
                for dt in dts {
                    t.push(t[t.len() - 1] + dt);
                }
                let pos: Vec<Vec<f64>> = vals.iter().map(|v| vec![v[0], v[1]]).collect();
                if quintic {
                    let vel: Vec<Vec<f64>> = vals.iter().map(|v| vec![v[2], -v[1]]).collect();
                    let acc: Vec<Vec<f64>> = vals.iter().map(|v| vec![v[1] * 3.0, v[0] - v[2]]).collect();
                    JointTrajectory::quintic_hermite(names(2), &t, &pos, &vel, &acc).unwrap()
                } else {
                    JointTrajectory::natural_cubic(names(2), &t, &pos).unwrap()
                }
            })
    })
}

/// max |q_j⁽ᵈ⁾| (d = 1: velocity, 2: acceleration) on a grid of `n` points over [ta, tb].
fn grid_max_of(tr: &JointTrajectory, d: usize, ta: f64, tb: f64, n: usize) -> [f64; 2] {
    let mut m = [0.0f64; 2];
    for i in 0..n {
        let t = ta + (tb - ta) * i as f64 / (n - 1) as f64;
        for (j, mj) in m.iter_mut().enumerate() {
            *mj = mj.max(eval1(tr, t, j)[d].abs());
        }
    }
    m
}

/// The bound of the derivative of order `d` (1: velocity, 2: acceleration) over [ta, tb].
fn bound_of(tr: &JointTrajectory, d: usize, ta: f64, tb: f64) -> [f64; 2] {
    let mut bound = [0.0; 2];
    match d {
        1 => tr.velocity_bound(ta, tb, &mut bound),
        _ => tr.acceleration_bound(ta, tb, &mut bound),
    }
    bound
}

/// The bound of order `d` over the interval of fractions `a`, `b` of the span dominates the
/// derivative on a dense grid.
fn check_dominates(tr: &JointTrajectory, d: usize, a: f64, b: f64) -> Result<(), TestCaseError> {
    let span = tr.t_end_s() - tr.t_start_s();
    let ta = tr.t_start_s() + span * a.min(b);
    let tb = tr.t_start_s() + span * a.max(b);
    let bound = bound_of(tr, d, ta, tb);
    let m = grid_max_of(tr, d, ta, tb, 1000);
    for j in 0..2 {
        prop_assert!(
            bound[j] >= m[j],
            "joint {}: bound {} < grid max {} on [{}, {}]",
            j,
            bound[j],
            m[j],
            ta,
            tb
        );
    }
    Ok(())
}

/// On an interval of width 1e-10 s at fraction `a` the bound of order `d` is tight: the
/// Bernstein coefficients differ from the derivative by about w·|next derivative| ≲ 1e-6. (At a
/// knot the neighbouring piece counts too; the random trajectories are C², so the bound stays
/// tight there as well.)
fn check_tight(tr: &JointTrajectory, d: usize, a: f64) -> Result<(), TestCaseError> {
    let ta = tr.t_start_s() + (tr.t_end_s() - tr.t_start_s() - 1e-10) * a;
    let tb = ta + 1e-10;
    let bound = bound_of(tr, d, ta, tb);
    let m = grid_max_of(tr, d, ta, tb, 1000);
    for j in 0..2 {
        prop_assert!(bound[j] >= m[j]);
        prop_assert!(
            bound[j] - m[j] <= 1e-6 * m[j].max(1.0),
            "joint {}: bound {} vs max {}",
            j,
            bound[j],
            m[j]
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn velocity_bound_dominates_the_velocity_on_a_dense_grid(tr in random_trajectory(), a in 0.0f64..1.0, b in 0.0f64..1.0) {
        check_dominates(&tr, 1, a, b)?;
    }

    #[test]
    fn velocity_bound_is_tight_on_small_intervals(tr in random_trajectory(), a in 0.0f64..1.0) {
        check_tight(&tr, 1, a)?;
    }

    #[test]
    fn acceleration_bound_dominates_the_acceleration_on_a_dense_grid(tr in random_trajectory(), a in 0.0f64..1.0, b in 0.0f64..1.0) {
        check_dominates(&tr, 2, a, b)?;
    }

    #[test]
    fn acceleration_bound_is_tight_on_small_intervals(tr in random_trajectory(), a in 0.0f64..1.0) {
        check_tight(&tr, 2, a)?;
    }
}

#[test]
fn velocity_bound_is_exact_for_a_monotone_derivative_on_a_whole_piece() {
    // q = t³ on [0, 1]: q̇ = 3t² has max 3 at t = 1; Bernstein coefficients (0, 0, 1, 3, ...)·… ≤ 3.
    let a = [0.0, 0.0, 0.0, 1.0];
    let t = [0.0, 1.0];
    let pos: Vec<Vec<f64>> = t.iter().map(|&x| vec![poly(&a, x)[0]]).collect();
    let tr = JointTrajectory::clamped_cubic(names(1), &t, &pos, &[0.0], &[3.0]).unwrap();
    let mut b = [0.0];
    tr.velocity_bound(0.0, 1.0, &mut b);
    assert!(b[0] >= 3.0 && b[0] < 3.0 + 1e-12, "{b:?}");
    // Outside the domain the clamped value q̇(t_end) counts, as eval returns it.
    tr.velocity_bound(5.0, 6.0, &mut b);
    assert!(b[0] >= 3.0 && b[0] < 3.0 + 1e-12, "{b:?}");
}

// ---------------------------------------------------------------------------------------------
// UMN arc (closed-form planar 2R IK)
// ---------------------------------------------------------------------------------------------

fn umn_arc_json(extra: &str) -> String {
    format!(
        r#"{{"kind": "arc", "center_m": [0.0, 0.0], "radius_m": 0.565, "start_angle_deg": -30.0,
            "end_angle_deg": 30.0, "speed_m_per_s": 0.42 {extra}}}"#
    )
}

fn spec(json: &str) -> TrajectoryDto {
    serde_json::from_str(json).unwrap()
}

fn build_umn(json: &str) -> Result<gaincert::trajectory::BuiltTrajectory, InputError> {
    build(
        &spec(json),
        &gaincert::input::Folder::working_directory(),
        &umn(),
        &TaskSpace::PlanarXy,
        &mut InputLog::default(),
    )
}

#[test]
fn umn_arc_follows_the_circle_at_constant_speed_on_the_negative_elbow() {
    let chain = umn();
    let built = build_umn(&umn_arc_json(r#", "elbow": "negative""#)).unwrap();
    let tr = &built.trajectory;
    let (r, v) = (0.565, 0.42);
    let duration = r * (PI / 3.0) / v;
    assert_eq!(tr.t_start_s(), 0.0);
    assert!(
        (tr.t_end_s() - duration).abs() < 1e-12,
        "{} vs {duration}",
        tr.t_end_s()
    );
    let info = built.cartesian.unwrap();
    assert!((info.duration_s - duration).abs() < 1e-12);
    assert!((info.length_m - r * PI / 3.0).abs() < 1e-12);
    assert!(
        info.knots >= 593,
        "1 mm spacing over 0.5917 m needs ≥ 593 knots, got {}",
        info.knots
    );
    assert!(info.max_tip_deviation_m <= 1e-6);
    assert_eq!(tr.joint_names(), &["joint1".to_owned(), "joint3".to_owned()]);

    let mut jac = Jacobian::default();
    let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    for i in 0..=2000 {
        let t = duration * i as f64 / 2000.0;
        tr.eval(t, &mut q, &mut qd, &mut qdd);
        assert!(q[1] < 0.0, "elbow negative: q2 = {} at t = {t}", q[1]);
        let phi = -PI / 6.0 + v * t / r;
        let p = tip_position(&chain, &q);
        let want = Vector3::new(r * phi.cos(), r * phi.sin(), p.z);
        assert!((p - want).norm() < 1e-6, "t {t}: tip {p:?} vs {want:?}");
        jacobian(&chain, &q, &mut jac);
        let tip_v: Vector3<f64> = (0..2).map(|k| jac.lin[k] * qd[k]).sum();
        assert!((tip_v.norm() - v).abs() < 1e-6 * v, "t {t}: |v| = {}", tip_v.norm());
        // Direction: counter-clockwise tangent.
        let tangent = Vector3::new(-phi.sin(), phi.cos(), 0.0);
        assert!((tip_v - tangent * v).norm() < 1e-6 * v);
    }
}

#[test]
fn umn_off_centre_arc_follows_the_circle() {
    // Centred away from joint 1 the joint motion is not linear in time: the spline matters.
    let chain = umn();
    let json = r#"{"kind": "arc", "center_m": [0.1, 0.05], "radius_m": 0.4, "start_angle_deg": 200,
                   "end_angle_deg": -45, "speed_m_per_s": 0.3, "elbow": "positive", "knot_spacing_m": 0.004}"#;
    let built = build_umn(json).unwrap();
    let info = built.cartesian.unwrap();
    let (r, v) = (0.4, 0.3);
    assert!((info.length_m - r * 245f64.to_radians()).abs() < 1e-12);
    assert!(
        info.max_tip_deviation_m > 1e-12,
        "the joint motion is curved: {}",
        info.max_tip_deviation_m
    );
    let tr = &built.trajectory;
    let mut jac = Jacobian::default();
    let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    for i in 0..=2000 {
        let t = tr.t_end_s() * i as f64 / 2000.0;
        tr.eval(t, &mut q, &mut qd, &mut qdd);
        // Clockwise from 200°.
        let phi = 200f64.to_radians() - v * t / r;
        jacobian(&chain, &q, &mut jac);
        let p = jac.world_tip_m;
        assert!(
            (p.x - 0.1 - r * phi.cos()).hypot(p.y - 0.05 - r * phi.sin()) < 1e-6,
            "t {t}"
        );
        let tip_v: Vector3<f64> = (0..2).map(|k| jac.lin[k] * qd[k]).sum();
        assert!((tip_v.norm() - v).abs() < 1e-6 * v, "t {t}: |v| = {}", tip_v.norm());
    }
}

#[test]
fn umn_positive_elbow_gives_the_other_branch() {
    let built = build_umn(&umn_arc_json(r#", "elbow": "positive""#)).unwrap();
    let mut q = [0.0; 2];
    for i in 0..=50 {
        built
            .trajectory
            .position(built.trajectory.t_end_s() * i as f64 / 50.0, &mut q);
        assert!(q[1] > 0.0);
    }
}

#[test]
fn planar_2r_closed_form_equals_dls() {
    let chain = umn();
    let arm = Planar2R::detect(&chain, &TaskSpace::PlanarXy).expect("the UMN arm is a planar 2R");
    for i in 0..=12 {
        let phi = (-30.0 + 5.0 * i as f64).to_radians();
        let target = Vector3::new(0.565 * phi.cos(), 0.565 * phi.sin(), 0.0);
        let cf = arm.solve([target.x, target.y], Elbow::Negative).unwrap();
        // DLS from a seed 0.1 rad off the closed form, an independent solution of the same problem.
        let mut q = [cf[0] + 0.1, cf[1] - 0.1];
        let res = solve_dls(&chain, &TaskSpace::PlanarXy, &target, &mut q).unwrap();
        assert!(res <= 1e-9);
        assert!(
            (q[0] - cf[0]).abs() < 1e-9 && (q[1] - cf[1]).abs() < 1e-9,
            "{q:?} vs {cf:?}"
        );
        // And the closed form really reaches the target.
        let p = tip_position(&chain, &cf);
        assert!((p.xy() - target.xy()).norm() < 1e-12);
    }
}

#[test]
fn umn_arc_errors_are_clear() {
    // Unreachable radius.
    let e = build_umn(&umn_arc_json(r#", "elbow": "negative""#).replace("0.565", "2.0")).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("trajectory"));
    assert!(
        e.message.contains("IK fails at t = 0.000000 s") && e.message.contains("reaches only"),
        "{e}"
    );
    // Elbow is required for the planar 2R.
    let e = build_umn(&umn_arc_json("")).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("trajectory.elbow"), "{e}");
    // Seeds are not used for it.
    let e = build_umn(&umn_arc_json(
        r#", "elbow": "negative", "ik_seed_rad": {"joint1": 0, "joint3": -1}"#,
    ))
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("trajectory.ik_seed_rad"), "{e}");
    // Radius, speed, angles, centre length, knot spacing.
    for (bad, field) in [
        (
            umn_arc_json(r#", "elbow": "negative""#).replace("0.565", "0.0"),
            "trajectory.radius_m",
        ),
        (
            umn_arc_json(r#", "elbow": "negative""#).replace("0.42", "-1"),
            "trajectory.speed_m_per_s",
        ),
        (
            umn_arc_json(r#", "elbow": "negative""#).replace("\"end_angle_deg\": 30.0", "\"end_angle_deg\": -30.0"),
            "trajectory.end_angle_deg",
        ),
        (
            umn_arc_json(r#", "elbow": "negative""#).replace("[0.0, 0.0]", "[0.0, 0.0, 0.0]"),
            "trajectory.center_m",
        ),
        (
            umn_arc_json(r#", "elbow": "negative", "knot_spacing_m": 0"#),
            "trajectory.knot_spacing_m",
        ),
        (
            umn_arc_json(r#", "elbow": "negative", "plane_u": [1, 0, 0]"#),
            "trajectory.plane_u",
        ),
    ] {
        let e = build_umn(&bad).unwrap_err();
        assert_eq!(e.field.as_deref(), Some(field), "{bad}: {e}");
    }
    // Knots too far apart: the spline leaves the path by more than 1 µm. (Not on the arc
    // above: centred on joint 1 its joint motion is linear in time and any spline is exact.)
    let line = r#"{"kind": "line", "start_m": [0.3, -0.3], "end_m": [0.3, 0.3], "speed_m_per_s": 0.4, "elbow": "negative", "knot_spacing_m": 0.2}"#;
    let e = build_umn(line).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("trajectory.knot_spacing_m"));
    assert!(e.message.contains("reduce knot_spacing_m"), "{e}");
}

#[test]
fn joint_limits_along_the_path_are_enforced_with_time_and_joint() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/umn/robot.json");
    let text = std::fs::read_to_string(&p).unwrap().replace(
        r#""lower_rad": -3.05, "upper_rad": 3.05"#,
        r#""lower_rad": -1.0, "upper_rad": 3.05"#,
    );
    let chain = robot_json::load(&p, &text).unwrap();
    // Elbow angle along the arc: cos ρ = (r² − l1² − l2²)/(2 l1 l2) ⇒ |ρ| ≈ 1.64 rad > 1.
    let e = build(
        &spec(&umn_arc_json(r#", "elbow": "negative""#)),
        &gaincert::input::Folder::working_directory(),
        &chain,
        &TaskSpace::PlanarXy,
        &mut InputLog::default(),
    )
    .unwrap_err();
    assert!(
        e.message.contains("joint `joint3`")
            && e.message.contains("t = 0.000000 s")
            && e.message.contains("outside its limits"),
        "{e}"
    );
}

#[test]
fn study_file_errors_name_the_study() {
    let e = build_for_study(
        &spec(&umn_arc_json("")),
        Path::new("studies/a.json"),
        &umn(),
        &TaskSpace::PlanarXy,
        &mut InputLog::default(),
    )
    .unwrap_err();
    assert_eq!(e.file, Path::new("studies/a.json"));
}

#[test]
fn spec_rejects_unknown_fields() {
    let r: Result<TrajectoryDto, _> = serde_json::from_str(&umn_arc_json(r#", "elbow": "negative", "radius": 1"#));
    assert!(r.is_err());
    let r: Result<TrajectoryDto, _> = serde_json::from_str(&umn_arc_json(r#", "elbow": "sideways""#));
    assert!(r.is_err());
}

// ---------------------------------------------------------------------------------------------
// Panda (damped least squares)
// ---------------------------------------------------------------------------------------------

const SEED: [f64; 7] = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8];

fn seed_json() -> String {
    let m: Vec<String> = SEED
        .iter()
        .enumerate()
        .map(|(i, v)| format!("\"panda_joint{}\": {v}", i + 1))
        .collect();
    format!("{{{}}}", m.join(", "))
}

/// Checks that the tip follows `ideal(t)` within 1e-6 m and moves at `speed`.
fn check_tip_follows(chain: &Chain, tr: &JointTrajectory, speed: f64, ideal: impl Fn(f64) -> Vector3<f64>) {
    let n = chain.dof();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut jac = Jacobian::default();
    for i in 0..=1000 {
        let t = tr.t_end_s() * i as f64 / 1000.0;
        tr.eval(t, &mut q, &mut qd, &mut qdd);
        jacobian(chain, &q, &mut jac);
        assert!(
            (jac.world_tip_m - ideal(t)).norm() < 1e-6,
            "t {t}: {:?} vs {:?}",
            jac.world_tip_m,
            ideal(t)
        );
        let v: Vector3<f64> = (0..n).map(|k| jac.lin[k] * qd[k]).sum();
        assert!((v.norm() - speed).abs() < 1e-5 * speed, "t {t}: |v| {}", v.norm());
        for (k, j) in chain.joints.iter().enumerate() {
            let l = j.limits.unwrap();
            assert!(q[k] >= l.lower && q[k] <= l.upper, "{} = {} at t {t}", j.name, q[k]);
        }
    }
}

#[test]
fn panda_line_with_dls() {
    let chain = panda();
    let p0 = tip_position(&chain, &SEED);
    let start = p0 + Vector3::new(0.02, -0.01, 0.01);
    let end = start + Vector3::new(0.1, 0.12, -0.08);
    let json = format!(
        r#"{{"kind": "line", "start_m": [{}, {}, {}], "end_m": [{}, {}, {}], "speed_m_per_s": 0.25, "ik_seed_rad": {}}}"#,
        start.x,
        start.y,
        start.z,
        end.x,
        end.y,
        end.z,
        seed_json()
    );
    let built = build(
        &spec(&json),
        &gaincert::input::Folder::working_directory(),
        &chain,
        &TaskSpace::Translation,
        &mut InputLog::default(),
    )
    .unwrap();
    let len = (end - start).norm();
    assert!((built.trajectory.t_end_s() - len / 0.25).abs() < 1e-12);
    let dir = (end - start) / len;
    check_tip_follows(&chain, &built.trajectory, 0.25, |t| start + dir * (0.25 * t));
}

#[test]
fn panda_3d_arc_with_dls_in_the_full_task() {
    let chain = panda();
    let p0 = tip_position(&chain, &SEED);
    let r = 0.08;
    let c30 = (30f64).to_radians();
    let (u, v) = (Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, c30.cos(), c30.sin()));
    // Start (φ = 0) at the seed's tip.
    let c = p0 - u * r;
    let json = format!(
        r#"{{"kind": "arc", "center_m": [{}, {}, {}], "radius_m": {r}, "start_angle_deg": 0, "end_angle_deg": 120,
            "speed_m_per_s": 0.2, "plane_u": [1, 0, 0], "plane_v": [0, {}, {}], "ik_seed_rad": {}}}"#,
        c.x,
        c.y,
        c.z,
        c30.cos(),
        c30.sin(),
        seed_json()
    );
    let task = TaskSpace::Full {
        characteristic_length_m: 0.5,
    };
    let built = build(
        &spec(&json),
        &gaincert::input::Folder::working_directory(),
        &chain,
        &task,
        &mut InputLog::default(),
    )
    .unwrap();
    let duration = r * (2.0 * PI / 3.0) / 0.2;
    assert!((built.trajectory.t_end_s() - duration).abs() < 1e-12);
    check_tip_follows(&chain, &built.trajectory, 0.2, |t| {
        let phi = 0.2 * t / r;
        c + (u * phi.cos() + v * phi.sin()) * r
    });
    // The first knot is the seed itself (the path starts at its tip): minimal motion.
    let mut q = vec![0.0; 7];
    built.trajectory.position(0.0, &mut q);
    for k in 0..7 {
        assert!((q[k] - SEED[k]).abs() < 1e-6, "{q:?}");
    }
}

#[test]
fn panda_errors() {
    let chain = panda();
    let base = r#""kind": "arc", "center_m": [0.3, 0.0, 0.5], "start_angle_deg": 0, "end_angle_deg": 90, "speed_m_per_s": 0.2, "plane_u": [1, 0, 0], "plane_v": [0, 1, 0]"#;
    let run = |extra: &str| {
        let json = format!("{{{base}, {extra}}}");
        build(
            &spec(&json),
            &gaincert::input::Folder::working_directory(),
            &chain,
            &TaskSpace::Translation,
            &mut InputLog::default(),
        )
        .unwrap_err()
    };
    // Unreachable: radius 2 m.
    let e = run(&format!(r#""radius_m": 2.0, "ik_seed_rad": {}"#, seed_json()));
    assert_eq!(e.field.as_deref(), Some("trajectory"));
    assert!(
        e.message
            .contains("IK fails at t = 0.000000 s for the target point [2.300000, 0.000000, 0.500000] m"),
        "{e}"
    );
    assert!(e.message.contains("damped least squares"), "{e}");
    // Seed required, complete, known joints.
    assert_eq!(
        run(r#""radius_m": 0.1"#).field.as_deref(),
        Some("trajectory.ik_seed_rad")
    );
    let e = run(&format!(
        r#""radius_m": 0.1, "ik_seed_rad": {}"#,
        seed_json().replace("\"panda_joint7\": 0.8", "\"panda_joint9\": 0.8")
    ));
    assert_eq!(e.field.as_deref(), Some("trajectory.ik_seed_rad.panda_joint9"), "{e}");
    let e = run(&format!(
        r#""radius_m": 0.1, "ik_seed_rad": {}"#,
        seed_json().replace(", \"panda_joint7\": 0.8", "")
    ));
    assert!(e.message.contains("missing joint `panda_joint7`"), "{e}");
    // Elbow is for planar 2R arms only.
    let e = run(&format!(
        r#""radius_m": 0.1, "elbow": "positive", "ik_seed_rad": {}"#,
        seed_json()
    ));
    assert_eq!(e.field.as_deref(), Some("trajectory.elbow"));
    // Plane vectors: unit, orthogonal, required in 3-D.
    let json = format!(
        r#"{{"kind": "arc", "center_m": [0.3, 0, 0.5], "radius_m": 0.1, "start_angle_deg": 0, "end_angle_deg": 90, "speed_m_per_s": 0.2, "plane_u": [1, 0, 0], "plane_v": [0.1, 1, 0], "ik_seed_rad": {}}}"#,
        seed_json()
    );
    let e = build(
        &spec(&json),
        &gaincert::input::Folder::working_directory(),
        &chain,
        &TaskSpace::Translation,
        &mut InputLog::default(),
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("trajectory.plane_v"), "{e}");
    let json = json.replace("[0.1, 1, 0]", "[0.6, 0.8, 0]");
    let e = build(
        &spec(&json),
        &gaincert::input::Folder::working_directory(),
        &chain,
        &TaskSpace::Translation,
        &mut InputLog::default(),
    )
    .unwrap_err();
    assert!(e.message.contains("orthogonal"), "{e}");
    let json = json.replace(r#", "plane_u": [1, 0, 0]"#, "");
    let e = build(
        &spec(&json),
        &gaincert::input::Folder::working_directory(),
        &chain,
        &TaskSpace::Translation,
        &mut InputLog::default(),
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("trajectory.plane_u"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------------------------

fn load(name: &str) -> Result<JointTrajectory, InputError> {
    load_file(&data(name), &umn(), &mut InputLog::default())
}

#[test]
fn csv_maps_columns_to_chain_order_and_interpolates_naturally() {
    let mut log = InputLog::default();
    let tr = load_file(&data("umn_ok.csv"), &umn(), &mut log).unwrap();
    assert_eq!(log.files.len(), 1);
    assert_eq!(tr.knots_s(), &[0.0, 0.5, 1.0, 1.5]);
    let mut q = [0.0; 2];
    tr.position(1.0, &mut q);
    assert_eq!(q, [0.8, -1.3], "joint1 then joint3 in chain order");
    // Compare with a natural spline built directly in chain order.
    let direct = JointTrajectory::natural_cubic(
        vec!["joint1".into(), "joint3".into()],
        &[0.0, 0.5, 1.0, 1.5],
        &[vec![0.5, -1.0], vec![0.6, -1.1], vec![0.8, -1.3], vec![0.7, -1.2]],
    )
    .unwrap();
    for i in 0..=30 {
        let t = 1.5 * i as f64 / 30.0;
        for j in 0..2 {
            assert_eq!(eval1(&tr, t, j), eval1(&direct, t, j));
        }
    }
    assert!(tr.scheme().contains("natural cubic spline through 4 CSV samples"));
}

#[test]
fn csv_errors_name_the_line() {
    let cases: [(&str, usize, Option<&str>, &str); 8] = [
        ("non_monotonic.csv", 4, Some("t"), "strictly increasing"),
        ("unknown_joint.csv", 1, Some("joint2"), "unknown joint `joint2`"),
        ("missing_joint.csv", 1, None, "missing column for joint `joint3`"),
        ("nan.csv", 3, Some("joint1"), "not a finite number"),
        ("single_row.csv", 2, None, "at least 2 data rows"),
        ("bad_header.csv", 1, None, "must start with the time column `t`"),
        ("wrong_columns.csv", 3, None, "row has 2 cells, expected 3"),
        ("non_numeric.csv", 3, Some("joint3"), "`abc` is not a number"),
    ];
    for (file, line, field, msg) in cases {
        let e = load(file).unwrap_err();
        assert_eq!(e.file, data(file));
        assert_eq!(e.line_col.map(|p| p.0), Some(line), "{file}: {e}");
        assert_eq!(e.field.as_deref(), field, "{file}: {e}");
        assert!(e.message.contains(msg), "{file}: {e}");
    }
    // Columns: `abc` starts at character 9 of `1.0,0.2,abc`, `joint2` at 10 of the header.
    assert_eq!(load("non_numeric.csv").unwrap_err().line_col, Some((3, 9)));
    assert_eq!(load("unknown_joint.csv").unwrap_err().line_col, Some((1, 10)));
}

#[test]
fn csv_empty_text_is_an_error() {
    let e = parse_csv(Path::new("e.csv"), "", &umn()).unwrap_err();
    assert!(e.line_col.is_some(), "{e}");
}

#[test]
fn unknown_extension_is_an_error() {
    let e = load_file(Path::new("traj.txt"), &umn(), &mut InputLog::default()).unwrap_err();
    assert!(e.message.contains("unknown trajectory file type"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// ROS JointTrajectory
// ---------------------------------------------------------------------------------------------

#[test]
fn ros_positions_only_is_linear_and_may_start_late() {
    let tr = load("ros_linear.yaml").unwrap();
    assert!(tr.scheme().starts_with("piecewise linear"), "{}", tr.scheme());
    assert_eq!(tr.knots_s(), &[0.5, 1.5, 2.0]);
    assert_eq!(tr.t_start_s(), 0.5);
    // joint_names [joint3, joint1] → chain order joint1, joint3; linear midpoint.
    let [q, qd, qdd] = eval1(&tr, 1.0, 0);
    assert!(
        (q - 0.6).abs() < 1e-15 && (qd - 0.2).abs() < 1e-14 && qdd == 0.0,
        "{q} {qd} {qdd}"
    );
    assert!((eval1(&tr, 1.0, 1)[0] + 1.1).abs() < 1e-15);
}

#[test]
fn ros_velocities_give_cubic_hermite() {
    let tr = load("ros_cubic.yaml").unwrap();
    assert!(tr.scheme().starts_with("cubic Hermite"), "{}", tr.scheme());
    assert_eq!(tr.knots_s(), &[0.0, 1.0, 2.25]);
    // Velocities are interpolated exactly at the points.
    let [q, qd, _] = eval1(&tr, 1.0, 0);
    assert!((q - 0.7).abs() < 1e-15 && (qd - 0.3).abs() < 1e-14);
    assert!((eval1(&tr, 1.0, 1)[1] + 0.2).abs() < 1e-14);
    assert!((eval1(&tr, 0.0, 1)[1] - 0.1).abs() < 1e-14);
    // Not linear between points.
    let lin = 0.5 + 0.2 * 0.5;
    assert!((eval1(&tr, 0.5, 0)[0] - lin).abs() > 1e-3);
}

#[test]
fn ros_accelerations_give_quintic_hermite_and_json_equals_yaml() {
    let yaml = load("ros_quintic.yaml").unwrap();
    let json = load("ros_quintic.json").unwrap();
    assert!(yaml.scheme().starts_with("quintic Hermite"), "{}", yaml.scheme());
    assert_eq!(yaml.knots_s(), json.knots_s());
    assert_eq!(yaml.scheme(), json.scheme());
    assert_eq!(yaml.knots_s(), &[0.0, 1.1, 2.0]);
    for i in 0..=100 {
        let t = 2.0 * i as f64 / 100.0;
        for j in 0..2 {
            let (a, b) = (eval1(&yaml, t, j), eval1(&json, t, j));
            for d in 0..3 {
                assert!((a[d] - b[d]).abs() < 1e-12, "t {t}: {a:?} vs {b:?}");
            }
        }
    }
    // Accelerations at the points (joint1 = second column of the file).
    assert!((eval1(&yaml, 1.1, 0)[2] + 0.4).abs() < 1e-12);
    assert!((eval1(&yaml, 1.1, 1)[2] - 0.5).abs() < 1e-12);
    assert!((eval1(&yaml, 0.0, 0)[2] - 0.2).abs() < 1e-12);
}

#[test]
fn ros_yaml_syntax_error_has_line_and_column() {
    let e = load("ros_syntax_error.yaml").unwrap_err();
    let (line, col) = e.line_col.expect("a position");
    assert!((5..=6).contains(&line) && col >= 1, "{e}");
    assert!(e.message.contains("':'"), "{e}");
}

#[test]
fn ros_errors_name_the_field() {
    let e = load("ros_wrong_length.yaml").unwrap_err();
    assert_eq!(e.field.as_deref(), Some("points[1].positions"), "{e}");
    assert!(e.message.contains("has 1 values, expected 2"), "{e}");
    let e = load("ros_unknown_field.yaml").unwrap_err();
    assert!(e.message.contains("velocity"), "{e}");
    assert_eq!(e.line_col.map(|p| p.0), Some(7), "{e}");

    let chain = umn();
    let p = Path::new("x.yaml");
    let doc = |names: &str, p1: &str| {
        format!(
            "joint_names: {names}\npoints:\n- positions: [0.1, 0.2]\n  time_from_start: {{sec: 0, nanosec: 0}}\n- {p1}\n  time_from_start: {{sec: 1, nanosec: 0}}\n"
        )
    };
    let e = parse_ros_yaml(p, &doc("[joint1, joint9]", "positions: [0.1, 0.2]"), &chain).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("joint_names[1]"));
    let e = parse_ros_yaml(p, &doc("[joint3]", "positions: [0.1]"), &chain).unwrap_err();
    assert!(e.message.contains("missing joint `joint1`"), "{e}");
    let e = parse_ros_yaml(p, &doc("[joint1, joint1]", "positions: [0.1, 0.2]"), &chain).unwrap_err();
    assert!(e.message.contains("appears twice"), "{e}");
    let e = parse_ros_yaml(p, &doc("[joint1, joint3]", "positions: [0.1, .nan]"), &chain).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("points[1].positions[1]"), "{e}");
    let e = parse_ros_yaml(
        p,
        &doc("[joint1, joint3]", "positions: [0.1, 0.2]\n  velocities: [0, 0]"),
        &chain,
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("points[1].velocities"), "{e}");
    let e = parse_ros_yaml(
        p,
        &doc("[joint1, joint3]", "positions: [0.1, 0.2]").replace("sec: 1", "sec: 0"),
        &chain,
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("points[1].time_from_start"), "{e}");
    let e = parse_ros_yaml(
        p,
        &doc("[joint1, joint3]", "positions: [0.1, 0.2]").replace("nanosec: 0}\n- ", "nanosec: 2000000000}\n- "),
        &chain,
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("points[0].time_from_start"), "{e}");
    let one =
        "joint_names: [joint1, joint3]\npoints:\n- positions: [0.1, 0.2]\n  time_from_start: {sec: 0, nanosec: 0}\n";
    let e = parse_ros_yaml(p, one, &chain).unwrap_err();
    assert!(e.message.contains("at least 2 points"), "{e}");
}

#[test]
fn build_loads_files_relative_to_the_base_dir() {
    // The folder of a (notional) study file in the data folder.
    let base = gaincert::input::Folder::of(&data("study.json"), "study", false);
    let mut log = InputLog::default();
    let s: TrajectoryDto = serde_json::from_str(r#"{"kind": "ros", "path": "ros_cubic.yaml"}"#).unwrap();
    let b = build(&s, &base, &umn(), &TaskSpace::PlanarXy, &mut log).unwrap();
    assert!(b.cartesian.is_none());
    assert_eq!(b.trajectory.knots_s(), &[0.0, 1.0, 2.25]);
    assert_eq!(log.files.len(), 1);
    let s: TrajectoryDto =
        serde_json::from_str(r#"{"kind": "joint_csv", "path": "umn_ok.csv", "comment": "x"}"#).unwrap();
    assert!(build(&s, &base, &umn(), &TaskSpace::PlanarXy, &mut log).is_ok());
    // Kind and extension must agree.
    let s: TrajectoryDto = serde_json::from_str(r#"{"kind": "joint_csv", "path": "ros_cubic.yaml"}"#).unwrap();
    let e = build(&s, &base, &umn(), &TaskSpace::PlanarXy, &mut log).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("trajectory.path"));
    // A file outside the folder is refused unless allowed, before anything is read.
    let s: TrajectoryDto =
        serde_json::from_str(r#"{"kind": "joint_csv", "path": "../trajectories/umn_ok.csv"}"#).unwrap();
    let e = build(&s, &base, &umn(), &TaskSpace::PlanarXy, &mut log).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("trajectory.path"));
    assert!(e.message.contains("--allow-outside-paths"), "{e}");
    let open = gaincert::input::Folder::of(&data("study.json"), "study", true);
    assert!(build(&s, &open, &umn(), &TaskSpace::PlanarXy, &mut log).is_ok());
}
