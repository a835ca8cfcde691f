//! Trajectory specifications of a study file and their conversion to a [`JointTrajectory`]:
//! Cartesian primitives (arc, line) through inverse kinematics, or joint-space files.
//!
//! A primitive is traversed at constant tip speed from t = 0 — the arm starts on the path at
//! full speed, there is no ramp. It becomes a joint trajectory by IK at knots equally spaced in
//! path length (at most `knot_spacing_m` apart, default [`settings::KNOT_SPACING_M`](crate::settings::KNOT_SPACING_M)) and a
//! clamped cubic spline through the knot solutions whose end velocities are q̇ = J⁺ẋ (ẋ the
//! exact path velocity at the ends, J⁺ the pseudo-inverse of the task's position rows). The
//! spline's tip is compared with the ideal primitive at every segment midpoint; a deviation
//! above [`MAX_TIP_DEVIATION_M`] is an error.

use super::{JointTrajectory, load_file};
use crate::input::{Folder, InputError, InputLog};
use crate::kinematics::ik::{Elbow, Planar2R, pseudo_inverse_velocity, solve_dls};
use crate::kinematics::{Jacobian, TaskSpace, jacobian};
use crate::model::Chain;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

/// Largest accepted deviation of the spline's tip from the primitive at segment midpoints (m).
pub const MAX_TIP_DEVIATION_M: f64 = 1e-6;
/// Largest number of IK knots (bounds memory and time for absurd spacings).
pub const MAX_KNOTS: usize = 1_000_000;
/// Tolerance on plane_u, plane_v being unit length and orthogonal.
const PLANE_TOL: f64 = 1e-9;

/// The commanded trajectory of a study (the study file's `trajectory` object).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectoryDto {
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
        #[serde(default, deserialize_with = "crate::input::unique_keys_opt")]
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
        #[serde(default, deserialize_with = "crate::input::unique_keys_opt")]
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

/// Builds the joint trajectory of a spec. Paths in `joint_csv`/`ros` resolve in `folder`. Errors about the spec's own fields carry the field (`trajectory.radius_m`, …)
/// and an **empty** `file`: the caller names the study file (or use [`build_for_study`]).
/// Errors inside a referenced trajectory file name that file.
pub fn build(
    spec: &TrajectoryDto,
    folder: &Folder,
    chain: &Chain,
    task: &TaskSpace,
    log: &mut InputLog,
) -> Result<BuiltTrajectory, InputError> {
    build_inner(spec, Path::new(""), folder, chain, task, log)
}

/// [`build`] for a spec read from `study_file`: relative paths resolve in the study file's
/// folder (and may not leave it), and errors about the spec's fields name `study_file`.
pub fn build_for_study(
    spec: &TrajectoryDto,
    study_file: &Path,
    chain: &Chain,
    task: &TaskSpace,
    log: &mut InputLog,
) -> Result<BuiltTrajectory, InputError> {
    build_inner(
        spec,
        study_file,
        &Folder::of(study_file, "study", false),
        chain,
        task,
        log,
    )
}

fn build_inner(
    spec: &TrajectoryDto,
    file: &Path,
    folder: &Folder,
    chain: &Chain,
    task: &TaskSpace,
    log: &mut InputLog,
) -> Result<BuiltTrajectory, InputError> {
    let fields = Fields::new(file, task);
    let (path, common) = match spec {
        TrajectoryDto::JointCsv { path, .. } | TrajectoryDto::Ros { path, .. } => {
            let csv = matches!(spec, TrajectoryDto::JointCsv { .. });
            return load_referenced(&fields, path, csv, folder, chain, log);
        }
        TrajectoryDto::Arc {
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
            let arc = ArcFields {
                center_m,
                radius_m: *radius_m,
                start_angle_deg: *start_angle_deg,
                end_angle_deg: *end_angle_deg,
                plane_u,
                plane_v,
            };
            let common = CommonFields::new(speed_m_per_s, elbow, ik_seed_rad, knot_spacing_m);
            (fields.arc(&arc)?, common)
        }
        TrajectoryDto::Line {
            start_m,
            end_m,
            speed_m_per_s,
            elbow,
            ik_seed_rad,
            knot_spacing_m,
            ..
        } => {
            let common = CommonFields::new(speed_m_per_s, elbow, ik_seed_rad, knot_spacing_m);
            (fields.line(start_m, end_m)?, common)
        }
    };
    build_cartesian(&fields, &path, &common, chain)
}

/// Field validation of a trajectory spec: errors name `trajectory.<field>` in `file`.
struct Fields<'a> {
    file: &'a Path,
    task: &'a TaskSpace,
    planar: bool,
}

impl<'a> Fields<'a> {
    fn new(file: &'a Path, task: &'a TaskSpace) -> Self {
        Self {
            file,
            task,
            planar: *task == TaskSpace::PlanarXy,
        }
    }

    /// An error about `trajectory.<field>` (`trajectory` itself when `field` is empty).
    fn err(&self, field: &str, msg: String) -> InputError {
        let field = if field.is_empty() {
            "trajectory".to_owned()
        } else {
            format!("trajectory.{field}")
        };
        InputError::new(self.file, Some(&field), msg)
    }

    fn finite(&self, field: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("expected a finite number, got {v}")))
        }
    }

    fn positive(&self, field: &str, v: f64, unit: &str) -> Result<f64, InputError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("expected a finite number > 0 ({unit}), got {v}")))
        }
    }

    /// A point of the task's dimension (2 for `planar_xy`, 3 otherwise), z = 0 when planar.
    fn point(&self, field: &str, v: &[f64]) -> Result<Vector3<f64>, InputError> {
        let dim = if self.planar { 2 } else { 3 };
        if v.len() != dim {
            return Err(self.err(
                field,
                format!(
                    "expected {dim} coordinates (m) for the `{}` task ({}), got {}",
                    self.task.name(),
                    if self.planar { "[x, y]" } else { "[x, y, z]" },
                    v.len()
                ),
            ));
        }
        for (i, &x) in v.iter().enumerate() {
            self.finite(&format!("{field}[{i}]"), x)?;
        }
        Ok(Vector3::new(v[0], v[1], if self.planar { 0.0 } else { v[2] }))
    }

    /// A point for messages, with the task's coordinates.
    fn fmt_point(&self, p: &Vector3<f64>) -> String {
        if self.planar {
            format!("[{:.6}, {:.6}]", p.x, p.y)
        } else {
            format!("[{:.6}, {:.6}, {:.6}]", p.x, p.y, p.z)
        }
    }

    /// The validated arc.
    fn arc(&self, a: &ArcFields) -> Result<TipPath, InputError> {
        let c = self.point("center_m", a.center_m)?;
        let r = self.positive("radius_m", a.radius_m, "m")?;
        let a0 = self.finite("start_angle_deg", a.start_angle_deg)?;
        let a1 = self.finite("end_angle_deg", a.end_angle_deg)?;
        if a0 == a1 {
            return Err(self.err(
                "end_angle_deg",
                format!("equals start_angle_deg ({a0}°): the arc has no length"),
            ));
        }
        let (u, v) = self.arc_plane(a.plane_u, a.plane_v)?;
        let sweep_rad = (a1 - a0).to_radians();
        let primitive = Primitive::Arc {
            c,
            u,
            v,
            r,
            phi0_rad: a0.to_radians(),
            dir: sweep_rad.signum(),
        };
        Ok(TipPath {
            primitive,
            length_m: r * sweep_rad.abs(),
            what: format!("arc of radius {r} m over {a0}°..{a1}°"),
        })
    }

    /// The arc's plane (u, v): world x, y for `planar_xy` (where giving them is an error),
    /// otherwise the given unit vectors, which must be orthogonal.
    fn arc_plane(
        &self,
        plane_u: &Option<[f64; 3]>,
        plane_v: &Option<[f64; 3]>,
    ) -> Result<(Vector3<f64>, Vector3<f64>), InputError> {
        if self.planar {
            for (name, p) in [("plane_u", plane_u), ("plane_v", plane_v)] {
                if p.is_some() {
                    return Err(self.err(
                        name,
                        "not allowed for the planar_xy task: the arc lies in the world xy plane".into(),
                    ));
                }
            }
            return Ok((Vector3::x(), Vector3::y()));
        }
        let (u, v) = (
            self.plane_vector("plane_u", plane_u)?,
            self.plane_vector("plane_v", plane_v)?,
        );
        if u.dot(&v).abs() > PLANE_TOL {
            return Err(self.err(
                "plane_v",
                format!(
                    "must be orthogonal to plane_u (|u·v| ≤ {PLANE_TOL:e}), got u·v = {}",
                    u.dot(&v)
                ),
            ));
        }
        Ok((u, v))
    }

    /// One of the arc's plane vectors of a 3-D task: required, unit length.
    fn plane_vector(&self, name: &str, p: &Option<[f64; 3]>) -> Result<Vector3<f64>, InputError> {
        let Some(p) = p else {
            return Err(self.err(
                name,
                format!(
                    "required for the `{}` task: the arc's plane is spanned by unit vectors plane_u, plane_v",
                    self.task.name()
                ),
            ));
        };
        let w = Vector3::from(*p);
        if !w.iter().all(|x| x.is_finite()) || (w.norm() - 1.0).abs() > PLANE_TOL {
            return Err(self.err(
                name,
                format!(
                    "expected a unit vector (|v| = 1 within {PLANE_TOL:e}), got {p:?} of length {}",
                    w.norm()
                ),
            ));
        }
        Ok(w)
    }

    /// The validated line.
    fn line(&self, start_m: &[f64], end_m: &[f64]) -> Result<TipPath, InputError> {
        let p0 = self.point("start_m", start_m)?;
        let p1 = self.point("end_m", end_m)?;
        let len = (p1 - p0).norm();
        if !(len.is_finite() && len > 0.0) {
            return Err(self.err("end_m", "equals start_m: the line has no length".into()));
        }
        Ok(TipPath {
            primitive: Primitive::Line {
                p0,
                unit: (p1 - p0) / len,
            },
            length_m: len,
            what: "line".to_owned(),
        })
    }
}

/// The arc's own fields of a [`TrajectoryDto::Arc`].
struct ArcFields<'s> {
    center_m: &'s [f64],
    radius_m: f64,
    start_angle_deg: f64,
    end_angle_deg: f64,
    plane_u: &'s Option<[f64; 3]>,
    plane_v: &'s Option<[f64; 3]>,
}

/// The fields every Cartesian primitive has (speed, IK choice, knot spacing), unvalidated.
struct CommonFields<'s> {
    speed_m_per_s: &'s f64,
    elbow: &'s Option<Elbow>,
    ik_seed_rad: &'s Option<BTreeMap<String, f64>>,
    knot_spacing_m: &'s Option<f64>,
}

impl<'s> CommonFields<'s> {
    fn new(
        speed_m_per_s: &'s f64,
        elbow: &'s Option<Elbow>,
        ik_seed_rad: &'s Option<BTreeMap<String, f64>>,
        knot_spacing_m: &'s Option<f64>,
    ) -> Self {
        Self {
            speed_m_per_s,
            elbow,
            ik_seed_rad,
            knot_spacing_m,
        }
    }
}

/// A validated primitive with its length and a description for the trajectory's scheme.
struct TipPath {
    primitive: Primitive,
    length_m: f64,
    what: String,
}

/// A `joint_csv` (`csv`) or `ros` trajectory: the file extension must fit the kind.
fn load_referenced(
    fields: &Fields,
    path: &str,
    csv: bool,
    folder: &Folder,
    chain: &Chain,
    log: &mut InputLog,
) -> Result<BuiltTrajectory, InputError> {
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
        return Err(fields.err(
            "path",
            format!(
                "`{path}`: a `{}` trajectory expects {expected}",
                if csv { "joint_csv" } else { "ros" }
            ),
        ));
    }
    let full = folder.resolve(path).map_err(|why| fields.err("path", why))?;
    let trajectory = load_file(&full, chain, log)?;
    Ok(BuiltTrajectory {
        trajectory,
        cartesian: None,
    })
}

/// The joint trajectory of a validated primitive: IK at the knots, the clamped spline with
/// end velocities J⁺ẋ, and the midpoint deviation check.
fn build_cartesian(
    fields: &Fields,
    path: &TipPath,
    common: &CommonFields,
    chain: &Chain,
) -> Result<BuiltTrajectory, InputError> {
    let length_m = path.length_m;
    let speed = fields.positive("speed_m_per_s", *common.speed_m_per_s, "m/s")?;
    let (spacing, segments) = knot_segments(fields, length_m, common.knot_spacing_m)?;
    let duration_s = length_m / speed;
    // Found here, where the speed enters, rather than as a bad knot time inside the spline.
    if !duration_s.is_finite() || duration_s > crate::settings::MAX_TRAJECTORY_TIME_S {
        return Err(fields.err(
            "speed_m_per_s",
            format!(
                "{speed} m/s over the path's {length_m:.6} m lasts {duration_s:e} s: expected a motion of at most {:e} s",
                crate::settings::MAX_TRAJECTORY_TIME_S
            ),
        ));
    }

    let arm = Planar2R::detect(chain, fields.task);
    let (ik, solver) = ik_method(fields, chain, arm, common)?;
    let names: Vec<String> = chain.joints.iter().map(|j| j.name.clone()).collect();
    let mut times = Vec::with_capacity(segments + 1);
    let mut knots: Vec<Vec<f64>> = Vec::with_capacity(segments + 1);
    let mut q = ik.start;
    for i in 0..=segments {
        let frac = i as f64 / segments as f64;
        let (s, t) = (length_m * frac, duration_s * frac);
        let target = path.primitive.point(s);
        ik_knot(
            fields,
            chain,
            ik.planar_2r,
            &target,
            t,
            knots.last().map(Vec::as_slice),
            &mut q,
        )?;
        times.push(t);
        knots.push(q.clone());
    }

    let mut jac = Jacobian::default();
    let end_vel = end_velocities(fields, chain, path, &knots, speed, &mut jac)?;
    let tr = JointTrajectory::clamped_cubic(names, &times, &knots, &end_vel[0], &end_vel[1])
        .map_err(|e| fields.err("", format!("internal spline construction failed: {e}")))?;
    let max_dev = max_tip_deviation(fields, chain, &path.primitive, &tr, &times, speed, &mut jac);
    if max_dev.is_nan() || max_dev > MAX_TIP_DEVIATION_M {
        return Err(fields.err(
            "knot_spacing_m",
            format!(
                "the joint spline through the IK knots deviates from the path by up to {max_dev:.3e} m at segment midpoints (accepted: {MAX_TIP_DEVIATION_M:e} m): reduce knot_spacing_m (now {spacing} m); a large deviation can also mean the IK switched branch near a singularity"
            ),
        ));
    }
    let n_knots = segments + 1;
    let scheme = format!(
        "clamped cubic spline through {n_knots} IK knots ({}, {length_m:.6} m at {speed} m/s, knots every {:.3e} m of path; {solver}; end velocities J⁺ẋ)",
        path.what,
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

/// The knot spacing (m) and the number of segments over `length_m` (at most [`MAX_KNOTS`]).
fn knot_segments(fields: &Fields, length_m: f64, spacing: &Option<f64>) -> Result<(f64, usize), InputError> {
    let spacing = match spacing {
        Some(s) => fields.positive("knot_spacing_m", *s, "m")?,
        None => crate::settings::KNOT_SPACING_M,
    };
    let segments_f = (length_m / spacing).ceil().max(1.0);
    if segments_f.is_nan() || segments_f >= MAX_KNOTS as f64 {
        return Err(fields.err(
            "knot_spacing_m",
            format!("{spacing} m over a {length_m} m path gives more than {MAX_KNOTS} IK knots: increase the spacing"),
        ));
    }
    Ok((spacing, segments_f as usize))
}

/// How the knots are solved: closed form for a planar 2R arm (with its elbow branch), or DLS
/// continued knot to knot from `start`.
struct IkMethod {
    planar_2r: Option<(Planar2R, Elbow)>,
    /// The first knot's DLS start (the seed), zeros for the closed form.
    start: Vec<f64>,
}

/// The IK solver of the spec (closed form for a planar 2R arm, DLS from the seed otherwise),
/// with its description for the trajectory's scheme.
fn ik_method(
    fields: &Fields,
    chain: &Chain,
    arm: Option<Planar2R>,
    common: &CommonFields,
) -> Result<(IkMethod, String), InputError> {
    let mut start = vec![0.0; chain.dof()];
    let (planar_2r, solver) = match (arm, common.elbow, common.ik_seed_rad) {
        (Some(_), None, _) => {
            return Err(fields.err(
                "elbow",
                "required for a planar 2R arm: choose the branch, `positive` or `negative` (the sign of the relative link angle, q2 for an arm without offsets)".into(),
            ));
        }
        (Some(_), Some(_), Some(_)) => {
            return Err(fields.err(
                "ik_seed_rad",
                "not used for a planar 2R arm (closed-form IK): remove it and choose the branch with `elbow`".into(),
            ));
        }
        (Some(arm), Some(e), None) => (Some((arm, *e)), format!("closed-form planar 2R IK, elbow {}", e.name())),
        (None, Some(_), _) => {
            return Err(fields.err(
                "elbow",
                "only for a planar 2R arm (2 revolute joints with world axes ±z and the planar_xy task); this arm uses damped least squares from `ik_seed_rad`".into(),
            ));
        }
        (None, None, None) => {
            return Err(fields.err(
                "ik_seed_rad",
                format!(
                    "required: the damped-least-squares IK starts from this configuration, a map from joint name to value (rad or m) for every joint: {}",
                    chain.joint_names().join(", ")
                ),
            ));
        }
        (None, None, Some(seed)) => {
            read_seed(fields, chain, seed, &mut start)?;
            (
                None,
                "damped-least-squares IK continued knot to knot from ik_seed_rad (minimal-motion branch)".to_owned(),
            )
        }
    };
    Ok((IkMethod { planar_2r, start }, solver))
}

/// The DLS seed into `q` (chain order): every joint, known names, finite values.
fn read_seed(fields: &Fields, chain: &Chain, seed: &BTreeMap<String, f64>, q: &mut [f64]) -> Result<(), InputError> {
    for (name, &v) in seed {
        let Some(j) = chain.joint_index(name) else {
            return Err(fields.err(
                &format!("ik_seed_rad.{name}"),
                format!(
                    "unknown joint `{name}`; the chain's joints are {}",
                    chain.joint_names().join(", ")
                ),
            ));
        };
        q[j] = fields.finite(&format!("ik_seed_rad.{name}"), v)?;
    }
    if let Some(j) = chain.joints.iter().find(|j| !seed.contains_key(&j.name)) {
        return Err(fields.err(
            "ik_seed_rad",
            format!("missing joint `{}`: give a seed value for every joint", j.name),
        ));
    }
    Ok(())
}

/// Solves the knot at time `t` for `target` into `q` (which holds the previous knot's solution,
/// or the seed) and checks the joint limits.
fn ik_knot(
    fields: &Fields,
    chain: &Chain,
    planar_2r: Option<(Planar2R, Elbow)>,
    target: &Vector3<f64>,
    t: f64,
    prev: Option<&[f64]>,
    q: &mut [f64],
) -> Result<(), InputError> {
    let fail = |msg: String| {
        fields.err(
            "",
            format!(
                "IK fails at t = {t:.6} s for the target point {} m: {msg}",
                fields.fmt_point(target)
            ),
        )
    };
    if let Some((arm, e)) = planar_2r {
        let sol = arm.solve([target.x, target.y], e).map_err(|e| fail(e.to_string()))?;
        for j in 0..2 {
            q[j] = match prev {
                // Continuity: the 2π representative nearest the previous knot.
                Some(prev) => sol[j] + 2.0 * PI * ((prev[j] - sol[j]) / (2.0 * PI)).round(),
                None => first_representative(chain, j, sol[j]),
            };
        }
    } else {
        solve_dls(chain, fields.task, target, q).map_err(|e| fail(e.to_string()))?;
    }
    for (j, joint) in chain.joints.iter().enumerate() {
        if let Some(why) = joint.limit_violation(q[j]) {
            return Err(fields.err(
                "",
                format!(
                    "at t = {t:.6} s (target point {} m) the IK puts {why}",
                    fields.fmt_point(target)
                ),
            ));
        }
    }
    Ok(())
}

/// End velocities q̇ = J⁺ ẋ at the first and last knot from the exact path velocity.
fn end_velocities(
    fields: &Fields,
    chain: &Chain,
    path: &TipPath,
    knots: &[Vec<f64>],
    speed: f64,
    jac: &mut Jacobian,
) -> Result<[Vec<f64>; 2], InputError> {
    let dof = chain.dof();
    let prim = &path.primitive;
    let mut end_vel = [vec![0.0; dof], vec![0.0; dof]];
    let ends = [(0, 0.0, "start"), (knots.len() - 1, path.length_m, "end")];
    for (k, (idx, s, label)) in ends.into_iter().enumerate() {
        jacobian(chain, &knots[idx], jac);
        let xd = prim.tangent(s) * speed;
        pseudo_inverse_velocity(jac, fields.task, &xd, &mut end_vel[k]).ok_or_else(|| {
            fields.err("", format!("the arm is singular at the {label} of the path ({} m): no joint velocity gives the tip speed there", fields.fmt_point(&prim.point(s))))
        })?;
    }
    Ok(end_vel)
}

/// Largest distance (m) between the spline's tip and the primitive at the segment midpoints,
/// in the task's position rows; NaN when any distance is NaN.
fn max_tip_deviation(
    fields: &Fields,
    chain: &Chain,
    prim: &Primitive,
    tr: &JointTrajectory,
    times: &[f64],
    speed: f64,
    jac: &mut Jacobian,
) -> f64 {
    let mut qm = vec![0.0; chain.dof()];
    let mut max_dev: f64 = 0.0;
    for w in times.windows(2) {
        let tm = 0.5 * (w[0] + w[1]);
        tr.position(tm, &mut qm);
        jacobian(chain, &qm, jac);
        let mut d = jac.world_tip_m - prim.point(speed * tm);
        if fields.planar {
            d.z = 0.0;
        }
        // NaN-propagating maximum: a NaN deviation must fail the check.
        let dn = d.norm();
        if dn.is_nan() || dn > max_dev {
            max_dev = dn;
        }
    }
    max_dev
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
