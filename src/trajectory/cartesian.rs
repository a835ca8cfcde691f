//! Trajectory specifications of a study file and their conversion to a [`JointTrajectory`]:
//! Cartesian primitives (arc, line) through inverse kinematics, or joint-space files.
//!
//! A primitive is traversed at constant tip speed from t = 0 — the arm starts on the path at
//! full speed, there is no ramp. It becomes a joint trajectory by IK at knots equally spaced in
//! path length (at most `knot_spacing_m` apart, default [`DEFAULT_KNOT_SPACING_M`]) and a
//! clamped cubic spline through the knot solutions whose end velocities are q̇ = J⁺ẋ (ẋ the
//! exact path velocity at the ends, J⁺ the pseudo-inverse of the task's position rows). The
//! spline's tip is compared with the ideal primitive at every segment midpoint; a deviation
//! above [`MAX_TIP_DEVIATION_M`] is an error.

use super::{JointTrajectory, load_file};
use crate::kinematics::ik::{Elbow, Planar2R, pseudo_inverse_velocity, solve_dls};
use crate::kinematics::{Jacobian, TaskSpace, jacobian};
use crate::model::{Chain, JointKind};
use crate::input::{InputError, InputLog};
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Default knot spacing along the tip path (m): 1 mm.
pub const DEFAULT_KNOT_SPACING_M: f64 = 1e-3;
/// Largest accepted deviation of the spline's tip from the primitive at segment midpoints (m).
pub const MAX_TIP_DEVIATION_M: f64 = 1e-6;
/// Largest number of IK knots (bounds memory and time for absurd spacings).
pub const MAX_KNOTS: usize = 1_000_000;
/// Tolerance on plane_u, plane_v being unit length and orthogonal.
const PLANE_TOL: f64 = 1e-9;

/// The commanded trajectory of a study (the study file's `trajectory` object).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// Circular arc of the tip: point(φ) = c + r (cos φ u + sin φ v), φ from the start to the
    /// end angle (either direction), at constant speed.
    Arc {
        /// Centre (m): [x, y] for the `planar_xy` task, [x, y, z] otherwise.
        center_m: Vec<f64>,
        /// Radius (m), > 0.
        radius_m: f64,
        /// Start angle φ0 (deg), measured from u towards v (from world x towards y when planar).
        start_angle_deg: f64,
        /// End angle φ1 (deg), ≠ φ0; may exceed 360° apart for several turns.
        end_angle_deg: f64,
        /// Tip speed (m/s), > 0.
        speed_m_per_s: f64,
        /// First unit vector of the arc's plane (required for 3-D tasks, not allowed for planar_xy).
        #[serde(default)]
        plane_u: Option<[f64; 3]>,
        /// Second unit vector of the arc's plane, orthogonal to plane_u (same rules).
        #[serde(default)]
        plane_v: Option<[f64; 3]>,
        /// Elbow branch: required for a planar 2R arm, not allowed otherwise.
        #[serde(default)]
        elbow: Option<Elbow>,
        /// DLS start configuration by joint name (rad or m): required unless planar 2R.
        #[serde(default)]
        ik_seed_rad: Option<BTreeMap<String, f64>>,
        /// Largest knot spacing along the path (m), default 0.001.
        #[serde(default)]
        knot_spacing_m: Option<f64>,
        /// Free text.
        #[serde(default)]
        comment: Option<String>,
    },
    /// Straight line of the tip from `start_m` to `end_m` at constant speed.
    Line {
        /// Start point (m): 2 values for `planar_xy`, 3 otherwise.
        start_m: Vec<f64>,
        /// End point (m), ≠ start.
        end_m: Vec<f64>,
        /// Tip speed (m/s), > 0.
        speed_m_per_s: f64,
        /// Elbow branch: required for a planar 2R arm, not allowed otherwise.
        #[serde(default)]
        elbow: Option<Elbow>,
        /// DLS start configuration by joint name (rad or m): required unless planar 2R.
        #[serde(default)]
        ik_seed_rad: Option<BTreeMap<String, f64>>,
        /// Largest knot spacing along the path (m), default 0.001.
        #[serde(default)]
        knot_spacing_m: Option<f64>,
        /// Free text.
        #[serde(default)]
        comment: Option<String>,
    },
    /// Joint-space CSV file (see [`super::parse_csv`]), path relative to the study file.
    JointCsv {
        /// Path of the `.csv` file.
        path: String,
        /// Free text.
        #[serde(default)]
        comment: Option<String>,
    },
    /// ROS `trajectory_msgs/JointTrajectory` in YAML or JSON (see [`super::from_ros`]).
    Ros {
        /// Path of the `.yaml`, `.yml` or `.json` file.
        path: String,
        /// Free text.
        #[serde(default)]
        comment: Option<String>,
    },
}

/// Facts about a trajectory built from a Cartesian primitive.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CartesianInfo {
    /// Path length (m).
    pub length_m: f64,
    /// Duration = length / speed (s).
    pub duration_s: f64,
    /// Number of IK knots (segments + 1).
    pub knots: usize,
    /// Largest distance between the spline's tip and the primitive at segment midpoints (m).
    pub max_tip_deviation_m: f64,
}

/// A built trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltTrajectory {
    /// The joint trajectory.
    pub trajectory: JointTrajectory,
    /// Present when the trajectory came from a Cartesian primitive.
    pub cartesian: Option<CartesianInfo>,
}

/// A validated primitive: point(s) and unit tangent at arc length s.
enum Primitive {
    Arc {
        c: Vector3<f64>,
        u: Vector3<f64>,
        v: Vector3<f64>,
        r: f64,
        phi0_rad: f64,
        dir: f64,
    },
    Line {
        p0: Vector3<f64>,
        unit: Vector3<f64>,
    },
}

impl Primitive {
    fn point(&self, s: f64) -> Vector3<f64> {
        match self {
            Primitive::Arc {
                c,
                u,
                v,
                r,
                phi0_rad,
                dir,
            } => {
                let (sn, cs) = (phi0_rad + dir * s / r).sin_cos();
                c + (u * cs + v * sn) * *r
            }
            Primitive::Line { p0, unit } => p0 + unit * s,
        }
    }

    fn tangent(&self, s: f64) -> Vector3<f64> {
        match self {
            Primitive::Arc {
                u, v, r, phi0_rad, dir, ..
            } => {
                let (sn, cs) = (phi0_rad + dir * s / r).sin_cos();
                (v * cs - u * sn) * *dir
            }
            Primitive::Line { unit, .. } => *unit,
        }
    }
}

/// Builds the joint trajectory of a spec. Paths in `joint_csv`/`ros` are relative to
/// `base_dir`. Errors about the spec's own fields carry the field (`trajectory.radius_m`, …)
/// and an **empty** `file`: the caller names the study file (or use [`build_for_study`]).
/// Errors inside a referenced trajectory file name that file.
pub fn build(
    spec: &TrajectorySpec,
    base_dir: &Path,
    chain: &Chain,
    task: &TaskSpace,
    log: &mut InputLog,
) -> Result<BuiltTrajectory, InputError> {
    build_inner(spec, Path::new(""), base_dir, chain, task, log)
}

/// [`build`] for a spec read from `study_file`: relative paths are resolved against the study
/// file's directory, and errors about the spec's fields name `study_file`.
pub fn build_for_study(
    spec: &TrajectorySpec,
    study_file: &Path,
    chain: &Chain,
    task: &TaskSpace,
    log: &mut InputLog,
) -> Result<BuiltTrajectory, InputError> {
    let base = study_file.parent().unwrap_or(Path::new(""));
    build_inner(spec, study_file, base, chain, task, log)
}

fn build_inner(
    spec: &TrajectorySpec,
    file: &Path,
    base_dir: &Path,
    chain: &Chain,
    task: &TaskSpace,
    log: &mut InputLog,
) -> Result<BuiltTrajectory, InputError> {
    let err = |field: &str, msg: String| {
        let field = if field.is_empty() {
            "trajectory".to_owned()
        } else {
            format!("trajectory.{field}")
        };
        InputError::new(file, Some(&field), msg)
    };
    let planar = *task == TaskSpace::PlanarXy;
    let dim = if planar { 2 } else { 3 };
    let finite = |field: &str, v: f64| {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(err(field, format!("expected a finite number, got {v}")))
        }
    };
    let positive = |field: &str, v: f64, unit: &str| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(err(field, format!("expected a finite number > 0 ({unit}), got {v}")))
        }
    };
    let point = |field: &str, v: &[f64]| -> Result<Vector3<f64>, InputError> {
        if v.len() != dim {
            return Err(err(
                field,
                format!(
                    "expected {dim} coordinates (m) for the `{}` task ({}), got {}",
                    task.name(),
                    if planar { "[x, y]" } else { "[x, y, z]" },
                    v.len()
                ),
            ));
        }
        for (i, &x) in v.iter().enumerate() {
            finite(&format!("{field}[{i}]"), x)?;
        }
        Ok(Vector3::new(v[0], v[1], if planar { 0.0 } else { v[2] }))
    };
    let (prim, length_m, speed, elbow, seed, spacing, what) = match spec {
        TrajectorySpec::JointCsv { path, .. } | TrajectorySpec::Ros { path, .. } => {
            let csv = matches!(spec, TrajectorySpec::JointCsv { .. });
            let ext = Path::new(path)
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            let ok = match ext.as_deref() {
                Some("csv") => csv,
                Some("yaml" | "yml" | "json") => !csv,
                _ => false,
            };
            if !ok {
                let expected = if csv {
                    "a `.csv` file"
                } else {
                    "a `.yaml`, `.yml` or `.json` file"
                };
                return Err(err(
                    "path",
                    format!(
                        "`{path}`: a `{}` trajectory expects {expected}",
                        if csv { "joint_csv" } else { "ros" }
                    ),
                ));
            }
            let full: PathBuf = base_dir.join(path);
            let trajectory = load_file(&full, chain, log)?;
            return Ok(BuiltTrajectory {
                trajectory,
                cartesian: None,
            });
        }
        TrajectorySpec::Arc {
            center_m,
            radius_m,
            start_angle_deg,
            end_angle_deg,
            speed_m_per_s,
            plane_u,
            plane_v,
            elbow,
            ik_seed_rad,
            knot_spacing_m,
            ..
        } => {
            let c = point("center_m", center_m)?;
            let r = positive("radius_m", *radius_m, "m")?;
            let a0 = finite("start_angle_deg", *start_angle_deg)?;
            let a1 = finite("end_angle_deg", *end_angle_deg)?;
            if a0 == a1 {
                return Err(err(
                    "end_angle_deg",
                    format!("equals start_angle_deg ({a0}°): the arc has no length"),
                ));
            }
            let (u, v) = if planar {
                for (name, p) in [("plane_u", plane_u), ("plane_v", plane_v)] {
                    if p.is_some() {
                        return Err(err(
                            name,
                            "not allowed for the planar_xy task: the arc lies in the world xy plane".into(),
                        ));
                    }
                }
                (Vector3::x(), Vector3::y())
            } else {
                let get = |name: &str, p: &Option<[f64; 3]>| -> Result<Vector3<f64>, InputError> {
                    let Some(p) = p else {
                        return Err(err(
                            name,
                            format!(
                                "required for the `{}` task: the arc's plane is spanned by unit vectors plane_u, plane_v",
                                task.name()
                            ),
                        ));
                    };
                    let w = Vector3::from(*p);
                    if !w.iter().all(|x| x.is_finite()) || (w.norm() - 1.0).abs() > PLANE_TOL {
                        return Err(err(
                            name,
                            format!(
                                "expected a unit vector (|v| = 1 within {PLANE_TOL:e}), got {p:?} of length {}",
                                w.norm()
                            ),
                        ));
                    }
                    Ok(w)
                };
                let (u, v) = (get("plane_u", plane_u)?, get("plane_v", plane_v)?);
                if u.dot(&v).abs() > PLANE_TOL {
                    return Err(err(
                        "plane_v",
                        format!(
                            "must be orthogonal to plane_u (|u·v| ≤ {PLANE_TOL:e}), got u·v = {}",
                            u.dot(&v)
                        ),
                    ));
                }
                (u, v)
            };
            let sweep_rad = (a1 - a0).to_radians();
            let prim = Primitive::Arc {
                c,
                u,
                v,
                r,
                phi0_rad: a0.to_radians(),
                dir: sweep_rad.signum(),
            };
            let len = r * sweep_rad.abs();
            (
                prim,
                len,
                speed_m_per_s,
                elbow,
                ik_seed_rad,
                knot_spacing_m,
                format!("arc of radius {r} m over {a0}°..{a1}°"),
            )
        }
        TrajectorySpec::Line {
            start_m,
            end_m,
            speed_m_per_s,
            elbow,
            ik_seed_rad,
            knot_spacing_m,
            ..
        } => {
            let p0 = point("start_m", start_m)?;
            let p1 = point("end_m", end_m)?;
            let len = (p1 - p0).norm();
            if !(len.is_finite() && len > 0.0) {
                return Err(err("end_m", "equals start_m: the line has no length".into()));
            }
            let prim = Primitive::Line {
                p0,
                unit: (p1 - p0) / len,
            };
            (
                prim,
                len,
                speed_m_per_s,
                elbow,
                ik_seed_rad,
                knot_spacing_m,
                "line".to_owned(),
            )
        }
    };
    let speed = positive("speed_m_per_s", *speed, "m/s")?;
    let spacing = match spacing {
        Some(s) => positive("knot_spacing_m", *s, "m")?,
        None => DEFAULT_KNOT_SPACING_M,
    };
    let segments_f = (length_m / spacing).ceil().max(1.0);
    if segments_f.is_nan() || segments_f >= MAX_KNOTS as f64 {
        return Err(err(
            "knot_spacing_m",
            format!("{spacing} m over a {length_m} m path gives more than {MAX_KNOTS} IK knots: increase the spacing"),
        ));
    }
    let segments = segments_f as usize;
    let duration_s = length_m / speed;

    // Solver choice: closed form for a planar 2R arm, DLS from the seed otherwise.
    let arm = Planar2R::detect(chain, task);
    let dof = chain.dof();
    let mut q = vec![0.0; dof];
    let solver = match (&arm, elbow, seed) {
        (Some(_), None, _) => {
            return Err(err(
                "elbow",
                "required for a planar 2R arm: choose the branch, `positive` or `negative` (the sign of the relative link angle, q2 for an arm without offsets)".into(),
            ));
        }
        (Some(_), Some(_), Some(_)) => {
            return Err(err(
                "ik_seed_rad",
                "not used for a planar 2R arm (closed-form IK): remove it and choose the branch with `elbow`".into(),
            ));
        }
        (Some(_), Some(e), None) => format!("closed-form planar 2R IK, elbow {}", e.name()),
        (None, Some(_), _) => {
            return Err(err(
                "elbow",
                "only for a planar 2R arm (2 revolute joints with world axes ±z and the planar_xy task); this arm uses damped least squares from `ik_seed_rad`".into(),
            ));
        }
        (None, None, None) => {
            return Err(err(
                "ik_seed_rad",
                format!(
                    "required: the damped-least-squares IK starts from this configuration, a map from joint name to value (rad or m) for every joint: {}",
                    chain.joint_names().join(", ")
                ),
            ));
        }
        (None, None, Some(seed)) => {
            for (name, &v) in seed {
                let Some(j) = chain.joint_index(name) else {
                    return Err(err(
                        &format!("ik_seed_rad.{name}"),
                        format!(
                            "unknown joint `{name}`; the chain's joints are {}",
                            chain.joint_names().join(", ")
                        ),
                    ));
                };
                q[j] = finite(&format!("ik_seed_rad.{name}"), v)?;
            }
            if let Some(j) = chain.joints.iter().find(|j| !seed.contains_key(&j.name)) {
                return Err(err(
                    "ik_seed_rad",
                    format!("missing joint `{}`: give a seed value for every joint", j.name),
                ));
            }
            "damped-least-squares IK continued knot to knot from ik_seed_rad (minimal-motion branch)".to_owned()
        }
    };

    let fmt_point = |p: &Vector3<f64>| {
        if planar {
            format!("[{:.6}, {:.6}]", p.x, p.y)
        } else {
            format!("[{:.6}, {:.6}, {:.6}]", p.x, p.y, p.z)
        }
    };
    let names: Vec<String> = chain.joints.iter().map(|j| j.name.clone()).collect();
    let mut times = Vec::with_capacity(segments + 1);
    let mut knots: Vec<Vec<f64>> = Vec::with_capacity(segments + 1);
    for i in 0..=segments {
        let frac = i as f64 / segments as f64;
        let (s, t) = (length_m * frac, duration_s * frac);
        let target = prim.point(s);
        let fail = |msg: String| {
            err(
                "",
                format!(
                    "IK fails at t = {t:.6} s for the target point {} m: {msg}",
                    fmt_point(&target)
                ),
            )
        };
        if let (Some(arm), Some(e)) = (&arm, elbow) {
            let sol = arm.solve([target.x, target.y], *e).map_err(|e| fail(e.to_string()))?;
            for j in 0..2 {
                q[j] = match knots.last() {
                    // Continuity: the 2π representative nearest the previous knot.
                    Some(prev) => sol[j] + 2.0 * PI * ((prev[j] - sol[j]) / (2.0 * PI)).round(),
                    None => first_representative(chain, j, sol[j]),
                };
            }
        } else {
            solve_dls(chain, task, &target, &mut q).map_err(|e| fail(e.to_string()))?;
        }
        for (j, joint) in chain.joints.iter().enumerate() {
            if let Some(l) = joint.limits
                && !(q[j] >= l.lower && q[j] <= l.upper)
            {
                return Err(err(
                    "",
                    format!(
                        "at t = {t:.6} s (target point {} m) the IK puts joint `{}` at {:.6} {}, outside its limits [{}, {}]",
                        fmt_point(&target),
                        joint.name,
                        q[j],
                        if joint.kind == JointKind::Revolute { "rad" } else { "m" },
                        l.lower,
                        l.upper
                    ),
                ));
            }
        }
        times.push(t);
        knots.push(q.clone());
    }

    // End velocities q̇ = J⁺ ẋ from the exact path velocity.
    let mut jac = Jacobian::default();
    let mut end_vel = [vec![0.0; dof], vec![0.0; dof]];
    for (k, (idx, s, label)) in [(0, 0.0, "start"), (segments, length_m, "end")].into_iter().enumerate() {
        jacobian(chain, &knots[idx], &mut jac);
        let xd = prim.tangent(s) * speed;
        pseudo_inverse_velocity(&jac, task, &xd, &mut end_vel[k]).ok_or_else(|| {
            err("", format!("the arm is singular at the {label} of the path ({} m): no joint velocity gives the tip speed there", fmt_point(&prim.point(s))))
        })?;
    }
    let tr = JointTrajectory::clamped_cubic(names, &times, &knots, &end_vel[0], &end_vel[1])
        .map_err(|e| err("", format!("internal spline construction failed: {e}")))?;

    // Tip deviation at segment midpoints, in the task's position rows.
    let mut qm = vec![0.0; dof];
    let mut max_dev: f64 = 0.0;
    for i in 0..segments {
        let tm = 0.5 * (times[i] + times[i + 1]);
        tr.position(tm, &mut qm);
        jacobian(chain, &qm, &mut jac);
        let mut d = jac.world_tip_m - prim.point(speed * tm);
        if planar {
            d.z = 0.0;
        }
        // NaN-propagating maximum: a NaN deviation must fail the check below.
        let dn = d.norm();
        if dn.is_nan() || dn > max_dev {
            max_dev = dn;
        }
    }
    if max_dev.is_nan() || max_dev > MAX_TIP_DEVIATION_M {
        return Err(err(
            "knot_spacing_m",
            format!(
                "the joint spline through the IK knots deviates from the path by up to {max_dev:.3e} m at segment midpoints (accepted: {MAX_TIP_DEVIATION_M:e} m): reduce knot_spacing_m (now {spacing} m); a large deviation can also mean the IK switched branch near a singularity"
            ),
        ));
    }
    let n_knots = segments + 1;
    let scheme = format!(
        "clamped cubic spline through {n_knots} IK knots ({what}, {length_m:.6} m at {speed} m/s, knots every {:.3e} m of path; {solver}; end velocities J⁺ẋ)",
        length_m / segments as f64
    );
    Ok(BuiltTrajectory {
        trajectory: tr.with_scheme(scheme),
        cartesian: Some(CartesianInfo {
            length_m,
            duration_s,
            knots: n_knots,
            max_tip_deviation_m: max_dev,
        }),
    })
}

/// The first knot's angle: among q + 2πk within joint j's limits, the one nearest 0 (the
/// principal value if the joint has no limits or none fits; the limit check reports it then).
fn first_representative(chain: &Chain, j: usize, q: f64) -> f64 {
    let Some(l) = chain.joints[j].limits else { return q };
    let k_lo = ((l.lower - q) / (2.0 * PI)).ceil();
    let k_hi = ((l.upper - q) / (2.0 * PI)).floor();
    if k_lo.is_nan() || k_hi.is_nan() || k_lo > k_hi {
        return q;
    }
    // k nearest −q/2π within [k_lo, k_hi].
    let k = (-q / (2.0 * PI)).round().clamp(k_lo, k_hi);
    q + 2.0 * PI * k
}
