//! Trajectory files: joint-space CSV and ROS `trajectory_msgs/JointTrajectory` (YAML or JSON).
//!
//! Columns and `joint_names` are mapped to chain order by name; every chain joint must appear
//! exactly once and no other joint may appear.

use super::{JointTrajectory, TrajectoryError};
use crate::input::{InputError, InputLog, parse_json};
use crate::model::Chain;
use crate::settings;
use serde::Deserialize;
use serde::de::{DeserializeOwned, IgnoredAny};
use std::path::Path;

/// Loads a trajectory file, dispatching on the extension: `.csv` ([`parse_csv`]),
/// `.yaml`/`.yml` ([`parse_ros_yaml`]) or `.json` ([`parse_ros_json`]). The file is read
/// through `log`, which records its hash.
pub fn load_file(path: &Path, chain: &Chain, log: &mut InputLog) -> Result<JointTrajectory, InputError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let parse: fn(&Path, &str, &Chain) -> Result<JointTrajectory, InputError> = match ext.as_deref() {
        Some("csv") => parse_csv,
        Some("yaml" | "yml") => parse_ros_yaml,
        Some("json") => parse_ros_json,
        _ => {
            return Err(InputError::new(
                path,
                None,
                "unknown trajectory file type: expected a joint-space `.csv` or a ROS JointTrajectory `.yaml`, `.yml` or `.json`",
            ));
        }
    };
    let text = log.read(path)?;
    parse(path, &text, chain)
}

/// Turns a constructor error into an input error; the loaders validate first, so this only
/// names the file and the point.
fn from_traj(path: &Path, field: &str, e: TrajectoryError) -> InputError {
    InputError::new(path, Some(field), e.to_string())
}

// ---------------------------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------------------------

/// 1-based character column of field `index` of the record starting at byte `record_byte`.
/// Exact for unquoted lines; for lines with quotes the record's first column is reported.
fn csv_column(text: &str, record_byte: u64, index: usize) -> usize {
    let start = usize::try_from(record_byte).unwrap_or(usize::MAX).min(text.len());
    let Some(rest) = text.get(start..) else { return 1 };
    let line = rest.lines().next().unwrap_or("");
    if line.contains('"') {
        return 1;
    }
    let mut col = 1;
    for (i, f) in line.split(',').enumerate() {
        if i == index {
            return col + f.chars().take_while(|c| c.is_whitespace()).count();
        }
        col += f.chars().count() + 1;
    }
    1
}

/// Parses a joint-space CSV trajectory.
///
/// Format: a header `t,<joint names…>` (any order of the joints; every chain joint exactly
/// once), then one row per sample: the time in s and the joint values in rad (revolute) or m
/// (prismatic). Whitespace around cells is ignored, lines starting with `#` are comments.
/// At least 2 rows with strictly increasing, finite times are required.
///
/// Interpolation: a natural cubic spline through the samples (C², q̈ = 0 at both ends).
pub fn parse_csv(path: &Path, text: &str, chain: &Chain) -> Result<JointTrajectory, InputError> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let csv_err = |e: csv::Error| -> InputError {
        let pos = e.position().map(|p| (p.line() as usize, csv_column(text, p.byte(), 0)));
        let msg = match e.kind() {
            csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
                format!("row has {len} cells, expected {expected_len} (one per header column)")
            }
            _ => format!("malformed CSV: {e}"),
        };
        let err = InputError::new(path, None, msg);
        match pos {
            Some((l, c)) => err.at(l, c),
            None => err,
        }
    };
    let header = rdr.headers().map_err(csv_err)?.clone();
    let header_line = header.position().map_or(1, |p| p.line() as usize);
    let header_byte = header.position().map_or(0, |p| p.byte());
    let at_header = |i: usize, field: Option<&str>, msg: String| {
        InputError::new(path, field, msg).at(header_line, csv_column(text, header_byte, i))
    };
    let expected_header = format!("`t,{}`", chain.joint_names().join(","));
    if header.is_empty() || header.get(0) != Some("t") {
        return Err(at_header(
            0,
            None,
            format!(
                "the header must start with the time column `t` (s), followed by the joint names, e.g. {expected_header}; got `{}`",
                header.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    // col_of[j]: CSV column of chain joint j.
    let mut col_of = vec![usize::MAX; chain.dof()];
    for (c, name) in header.iter().enumerate().skip(1) {
        let Some(j) = chain.joint_index(name) else {
            return Err(at_header(
                c,
                Some(name),
                format!(
                    "unknown joint `{name}` in the header; expected the header {expected_header} (joints in any order)"
                ),
            ));
        };
        if col_of[j] != usize::MAX {
            return Err(at_header(
                c,
                Some(name),
                format!("joint `{name}` appears twice in the header"),
            ));
        }
        col_of[j] = c;
    }
    if let Some(j) = col_of.iter().position(|&c| c == usize::MAX) {
        let name = &chain.joints[j].name;
        return Err(at_header(
            0,
            None,
            format!("missing column for joint `{name}`; expected the header {expected_header}"),
        ));
    }

    let mut times = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut last_line = header_line;
    for rec in rdr.records() {
        let rec = rec.map_err(csv_err)?;
        let (line, byte) = rec
            .position()
            .map_or((last_line + 1, 0), |p| (p.line() as usize, p.byte()));
        last_line = line;
        let cell = |c: usize| -> Result<f64, InputError> {
            let name = &header[c];
            let s = &rec[c];
            let at = |msg: String| InputError::new(path, Some(name), msg).at(line, csv_column(text, byte, c));
            let unit = if c == 0 { "s" } else { "rad or m" };
            let v: f64 = s
                .parse()
                .map_err(|_| at(format!("`{s}` is not a number (expected {unit})")))?;
            if !v.is_finite() {
                return Err(at(format!("{v} is not a finite number (expected {unit})")));
            }
            Ok(v)
        };
        let t = cell(0)?;
        if let Some(&prev) = times.last()
            && t <= prev
        {
            return Err(InputError::new(
                path,
                Some("t"),
                format!("time {t} s is not after the previous row's {prev} s: times must be strictly increasing"),
            )
            .at(line, csv_column(text, byte, 0)));
        }
        if !super::poly::time_in_range(times.last().copied(), t) {
            return Err(InputError::new(
                path,
                Some("t"),
                format!(
                    "time {t:e} s: expected |t| ≤ {:e} s and at least {:e} s after the previous row",
                    settings::MAX_TRAJECTORY_TIME_S,
                    settings::MIN_TRAJECTORY_STEP_S
                ),
            )
            .at(line, csv_column(text, byte, 0)));
        }
        let mut q = Vec::with_capacity(chain.dof());
        for (j, &c) in col_of.iter().enumerate() {
            let v = cell(c)?;
            if let Some(why) = chain.joints[j].limit_violation(v) {
                return Err(InputError::new(path, Some(&header[c]), why).at(line, csv_column(text, byte, c)));
            }
            q.push(v);
        }
        times.push(t);
        rows.push(q);
    }
    if rows.len() < 2 {
        return Err(InputError::new(
            path,
            None,
            format!(
                "a joint-space CSV trajectory needs at least 2 data rows after the header, got {}",
                rows.len()
            ),
        )
        .at(last_line, 1));
    }
    let names = chain.joints.iter().map(|j| j.name.clone()).collect();
    let tr = JointTrajectory::natural_cubic(names, &times, &rows).map_err(|e| from_traj(path, "t", e))?;
    let n = rows.len();
    Ok(tr.with_scheme(format!("natural cubic spline through {n} CSV samples")))
}

// ---------------------------------------------------------------------------------------------
// ROS trajectory_msgs/JointTrajectory
// ---------------------------------------------------------------------------------------------

/// `trajectory_msgs/JointTrajectory` (ROS 2 field names).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosTrajectoryDto {
    /// `std_msgs/Header` (ignored: the trajectory starts at its first point's time_from_start).
    #[serde(default)]
    pub header: Option<IgnoredAny>,
    /// Joint names, in the order of the values in each point.
    pub joint_names: Vec<String>,
    /// The trajectory points.
    pub points: Vec<RosPointDto>,
}

/// `trajectory_msgs/JointTrajectoryPoint`. Empty lists count as absent (as in ROS messages).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosPointDto {
    /// Positions (rad or m), one per joint name.
    pub positions: Vec<f64>,
    /// Velocities (rad/s or m/s), one per joint name, or absent/empty.
    #[serde(default)]
    pub velocities: Option<Vec<f64>>,
    /// Accelerations (rad/s² or m/s²), one per joint name, or absent/empty; need velocities.
    #[serde(default)]
    pub accelerations: Option<Vec<f64>>,
    /// Efforts (ignored).
    #[serde(default)]
    pub effort: Option<IgnoredAny>,
    /// Time of the point from the trajectory start.
    pub time_from_start: RosDurationDto,
}

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosDurationDto {
    /// Whole seconds (≥ 0).
    pub sec: i64,
    /// Nanoseconds, 0 ≤ nanosec < 10⁹.
    pub nanosec: u64,
}

/// Parses YAML into a DTO, reporting the field path and line/column of the first problem.
pub fn parse_yaml<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, InputError> {
    let mut opts = serde_saphyr::options::Options::default();
    opts.with_snippet = false;
    let mut field = String::new();
    let res = serde_saphyr::with_deserializer_from_str_with_options(text, opts, |de| {
        serde_path_to_error::deserialize(de).map_err(|e| {
            field = e.path().to_string();
            e.into_inner()
        })
    });
    res.map_err(|e| {
        let loc = e.location();
        let mut msg = e.without_snippet().to_string();
        // The message may carry its own position suffix; we print the position ourselves.
        if let Some(i) = msg.rfind(" at line ") {
            msg.truncate(i);
        }
        let field = (field != "." && !field.is_empty()).then_some(field);
        let err = InputError::new(path, field.as_deref(), msg);
        match loc {
            Some(l) if l.line() > 0 => err.at(l.line() as usize, l.column() as usize),
            _ => err,
        }
    })
}

/// Parses a ROS `trajectory_msgs/JointTrajectory` in YAML (as `ros2 topic echo` prints it).
/// See [`from_ros`] for the interpolation.
pub fn parse_ros_yaml(path: &Path, text: &str, chain: &Chain) -> Result<JointTrajectory, InputError> {
    from_ros(path, parse_yaml(path, text)?, chain)
}

/// Parses a ROS `trajectory_msgs/JointTrajectory` in JSON. See [`from_ros`].
pub fn parse_ros_json(path: &Path, text: &str, chain: &Chain) -> Result<JointTrajectory, InputError> {
    from_ros(path, parse_json(path, text)?, chain)
}

/// Validates a ROS trajectory and interpolates it as ros2_control's
/// joint_trajectory_controller does: positions only → piecewise linear; positions and
/// velocities → cubic Hermite; positions, velocities and accelerations → quintic Hermite.
/// The fields present must be the same in every point. A first point with time_from_start > 0
/// simply starts the trajectory there.
pub fn from_ros(path: &Path, dto: RosTrajectoryDto, chain: &Chain) -> Result<JointTrajectory, InputError> {
    let err = |field: String, msg: String| InputError::new(path, Some(&field), msg);
    let expected = format!("[{}]", chain.joint_names().join(", "));
    // perm[k] = chain index of the k-th joint name.
    let mut perm = Vec::with_capacity(dto.joint_names.len());
    for (k, name) in dto.joint_names.iter().enumerate() {
        let Some(j) = chain.joint_index(name) else {
            return Err(err(
                format!("joint_names[{k}]"),
                format!("unknown joint `{name}`; the chain's joints are {expected}"),
            ));
        };
        if perm.contains(&j) {
            return Err(err(
                format!("joint_names[{k}]"),
                format!("joint `{name}` appears twice"),
            ));
        }
        perm.push(j);
    }
    if let Some(j) = (0..chain.dof()).find(|j| !perm.contains(j)) {
        return Err(err(
            "joint_names".into(),
            format!(
                "missing joint `{}`; every chain joint must be listed: {expected}",
                chain.joints[j].name
            ),
        ));
    }
    let n = dto.points.len();
    if n < 2 {
        return Err(err(
            "points".into(),
            format!("a trajectory needs at least 2 points, got {n}"),
        ));
    }
    let present = |v: &Option<Vec<f64>>| v.as_ref().is_some_and(|v| !v.is_empty());
    let has_vel = present(&dto.points[0].velocities);
    let has_acc = present(&dto.points[0].accelerations);
    if has_acc && !has_vel {
        return Err(err(
            "points[0].accelerations".into(),
            "accelerations without velocities: give velocities too (quintic interpolation) or drop accelerations"
                .into(),
        ));
    }
    let dof = chain.dof();
    let mut times = Vec::with_capacity(n);
    let (mut pos, mut vel, mut acc) = (Vec::with_capacity(n), Vec::new(), Vec::new());
    for (i, p) in dto.points.iter().enumerate() {
        let d = p.time_from_start;
        if d.sec < 0 || d.nanosec >= 1_000_000_000 {
            return Err(err(
                format!("points[{i}].time_from_start"),
                format!(
                    "expected sec ≥ 0 and 0 ≤ nanosec < 1000000000, got sec {}, nanosec {}",
                    d.sec, d.nanosec
                ),
            ));
        }
        let t = d.sec as f64 + d.nanosec as f64 * 1e-9;
        if let Some(&prev) = times.last()
            && t <= prev
        {
            return Err(err(
                format!("points[{i}].time_from_start"),
                format!("time {t} s is not after the previous point's {prev} s: times must be strictly increasing"),
            ));
        }
        if !super::poly::time_in_range(times.last().copied(), t) {
            return Err(err(
                format!("points[{i}].time_from_start"),
                format!(
                    "time {t:e} s: expected at most {:e} s and at least {:e} s after the previous point",
                    settings::MAX_TRAJECTORY_TIME_S,
                    settings::MIN_TRAJECTORY_STEP_S
                ),
            ));
        }
        times.push(t);
        let take = |what: &str, v: Option<&Vec<f64>>, want: bool, out: &mut Vec<Vec<f64>>| -> Result<(), InputError> {
            let field = format!("points[{i}].{what}");
            // Empty optional lists mean "absent", as in ROS messages; positions are always required.
            let v = v.filter(|v| what == "positions" || !v.is_empty());
            match (v, want) {
                (None, false) => Ok(()),
                (Some(_), false) | (None, true) => Err(err(
                    field,
                    format!(
                        "points[0] {} {what} but this point {}: give {what} for every point or for none",
                        if want { "has" } else { "has no" },
                        if want { "has none" } else { "has them" },
                    ),
                )),
                (Some(v), true) => {
                    if v.len() != perm.len() {
                        return Err(err(
                            field,
                            format!("has {} values, expected {} (one per joint name)", v.len(), perm.len()),
                        ));
                    }
                    let mut row = vec![0.0; dof];
                    for (k, (&x, &j)) in v.iter().zip(&perm).enumerate() {
                        if !x.is_finite() {
                            return Err(err(
                                format!("{field}[{k}]"),
                                format!("expected a finite number, got {x}"),
                            ));
                        }
                        if what == "positions"
                            && let Some(why) = chain.joints[j].limit_violation(x)
                        {
                            return Err(err(format!("{field}[{k}]"), why));
                        }
                        row[j] = x;
                    }
                    out.push(row);
                    Ok(())
                }
            }
        };
        take("positions", Some(&p.positions), true, &mut pos)?;
        take("velocities", p.velocities.as_ref(), has_vel, &mut vel)?;
        take("accelerations", p.accelerations.as_ref(), has_acc, &mut acc)?;
    }
    let names: Vec<String> = chain.joints.iter().map(|j| j.name.clone()).collect();
    let res = match (has_vel, has_acc) {
        (false, _) => JointTrajectory::piecewise_linear(names, &times, &pos),
        (true, false) => JointTrajectory::cubic_hermite(names, &times, &pos, &vel),
        (true, true) => JointTrajectory::quintic_hermite(names, &times, &pos, &vel, &acc),
    };
    let tr = res.map_err(|e| from_traj(path, "points", e))?;
    let scheme = match (has_vel, has_acc) {
        (false, _) => "piecewise linear (positions only)",
        (true, false) => "cubic Hermite (positions and velocities)",
        (true, true) => "quintic Hermite (positions, velocities and accelerations)",
    };
    Ok(tr.with_scheme(format!(
        "{scheme} through {n} ROS JointTrajectory points, as ros2_control interpolates"
    )))
}
