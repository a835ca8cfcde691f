//! A catalogue of bad inputs through the real binary (issue 17, item 6): every command and every
//! file kind, each case asserting exit code 2, a message naming the culprit (file, field, line
//! or flag), no panic and no signal, an exit within a deadline, and nothing left behind in its
//! folder (no output, no temporary `.gaincert-tmp-*` file, every pre-existing file untouched).
//!
//! Each case runs in its own temporary folder, which is also the child's working folder, so the
//! arguments use relative names and default outputs would land where the check sees them.
//! `GAINCERT_BAD_INPUT_SHOW=1` prints every case's command, exit status and stderr;
//! `GAINCERT_BAD_INPUT_ONLY=name,…` runs only those cases.

use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::hash::{DefaultHasher, Hasher};
use std::io::Read;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Longest a case may run before it is killed and reported as a hang.
const DEADLINE: Duration = Duration::from_secs(60);
/// Cases run at once.
const THREADS: usize = 4;

const BIN: &str = env!("CARGO_BIN_EXE_gaincert");

// ---------------------------------------------------------------------------------------------
// The case folder

/// A case's folder: the child's working folder and where the case's input files live.
struct Dir {
    path: PathBuf,
}

impl Dir {
    fn p(&self, f: &str) -> PathBuf {
        self.path.join(f)
    }
    fn write(&self, f: &str, bytes: impl AsRef<[u8]>) {
        let p = self.p(f);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).unwrap();
        }
        std::fs::write(p, bytes).unwrap();
    }
    fn read(&self, f: &str) -> String {
        std::fs::read_to_string(self.p(f)).unwrap()
    }
    fn mkdir(&self, f: &str) {
        std::fs::create_dir_all(self.p(f)).unwrap();
    }
    fn symlink(&self, target: &str, f: &str) {
        std::os::unix::fs::symlink(target, self.p(f)).unwrap();
    }
    fn fifo(&self, f: &str) {
        let ok = Command::new("mkfifo").arg(self.p(f)).status().unwrap();
        assert!(ok.success(), "mkfifo {f}");
    }
    /// Edits a JSON file of the folder.
    fn edit(&self, f: &str, edit: impl FnOnce(&mut Value)) {
        let mut v: Value = serde_json::from_str(&self.read(f)).unwrap();
        edit(&mut v);
        self.write(f, serde_json::to_string_pretty(&v).unwrap());
    }
    /// Runs gaincert in the folder as part of a case's setup; it must not fail on bad input.
    fn gaincert(&self, args: &[&str]) -> Vec<u8> {
        let o = Command::new(BIN)
            .args(args)
            .current_dir(&self.path)
            .env("CI", "1")
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert!(
            matches!(o.status.code(), Some(0 | 1)),
            "setup `gaincert {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr)
        );
        o.stdout
    }
    /// Runs gaincert in the folder and writes what it prints to `file`.
    fn gaincert_stdout(&self, args: &[&str], file: &str) {
        let out = self.gaincert(args);
        self.write(file, out);
    }
}

/// The UMN study, robot and gains files (specs/umn).
fn umn(d: &Dir) {
    let specs = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/umn");
    for f in ["study.json", "robot.json", "gains.json"] {
        std::fs::copy(specs.join(f), d.p(f)).unwrap();
    }
}

fn study(d: &Dir, edit: impl FnOnce(&mut Value)) {
    umn(d);
    d.edit("study.json", edit);
}

/// The UMN study following a joint-space CSV `traj.csv`.
fn csv_study(d: &Dir, csv: impl AsRef<[u8]>) {
    study(d, |v| {
        v["trajectory"] = json!({"kind": "joint_csv", "path": "traj.csv"})
    });
    d.write("traj.csv", csv);
}

/// The UMN study following a ROS JointTrajectory file `file` (YAML or JSON).
fn ros_study(d: &Dir, file: &str, text: impl AsRef<[u8]>) {
    study(d, |v| v["trajectory"] = json!({"kind": "ros", "path": file}));
    d.write(file, text);
}

/// The UMN study with the arm described by the URDF `arm.urdf`.
fn urdf_study(d: &Dir, urdf: impl AsRef<[u8]>) {
    study(d, |v| {
        v["robot"] = json!({"file": "arm.urdf", "base_link": "base", "tip_link": "link2",
                            "tip_offset_m": [0.398, 0.0, 0.0]})
    });
    d.write("arm.urdf", urdf);
}

/// The UMN arm as a URDF (joints `joint1`, `joint3`; links `base`, `link1`, `link2`).
const ARM_URDF: &str = r#"<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.26675 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0" ixy="0" ixz="0" iyy="0.066648" iyz="0" izz="0.066648"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.25059 0 0" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.0" ixy="0" ixz="0" iyy="0.056935" iyz="0" izz="0.056935"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="100" velocity="10"/>
  </joint>
  <joint name="joint3" type="revolute">
    <origin xyz="0.388 0 0" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="100" velocity="10"/>
  </joint>
</robot>
"#;

/// A good joint-space trajectory of the UMN arm.
const TRAJ_CSV: &str = "t,joint1,joint3\n0.0,-0.5,-1.2\n1.0,0.0,-1.2\n2.0,0.5,-1.2\n";

/// A good ROS JointTrajectory of the UMN arm (YAML).
const ROS_YAML: &str = "joint_names: [joint1, joint3]
points:
- positions: [0.5, -1.0]
  time_from_start: {sec: 0, nanosec: 0}
- positions: [0.7, -1.2]
  time_from_start: {sec: 1, nanosec: 0}
- positions: [0.9, -1.1]
  time_from_start: {sec: 2, nanosec: 0}
";

/// The same trajectory as JSON.
const ROS_JSON: &str = r#"{
  "joint_names": ["joint1", "joint3"],
  "points": [
    {"positions": [0.5, -1.0], "time_from_start": {"sec": 0, "nanosec": 0}},
    {"positions": [0.7, -1.2], "time_from_start": {"sec": 1, "nanosec": 0}},
    {"positions": [0.9, -1.1], "time_from_start": {"sec": 2, "nanosec": 0}}
  ]
}
"#;

/// A good ros2_control gain file for the UMN arm.
const CONTROLLERS_YAML: &str = "controller_manager:
  ros__parameters:
    update_rate: 147
    umn_controller:
      type: joint_trajectory_controller/JointTrajectoryController
umn_controller:
  ros__parameters:
    joints: [joint1, joint3]
    command_interfaces: [effort]
    gains:
      joint1: {p: 315.0, d: 35.0}
      joint3: {p: 111.0, d: 13.1}
";

/// The UMN files and a proposed ros2_control gain file `prop.yaml`.
fn ros2_gains(d: &Dir, yaml: impl AsRef<[u8]>) {
    umn(d);
    d.write("prop.yaml", yaml);
}

/// Cheap certificate settings for audits (the bounds hold at any setting).
const FAST: &[&str] = &[
    "--initial-samples",
    "64",
    "--tolerance",
    "0.05",
    "--max-samples",
    "4096",
];

/// Writes shard `shard` of a generated audit of the UMN arm to `out`.
fn shard(d: &Dir, seed: &str, shard: &str, out: &str) {
    let mut a = vec![
        "audit",
        "--study",
        "study.json",
        "--criterion",
        "eq19",
        "--generate",
        "4",
    ];
    a.extend_from_slice(&["--seed", seed, "--shard", shard, "--out", out]);
    a.extend_from_slice(FAST);
    d.gaincert(&a);
}

/// The UMN files and both shards of one audit: `s1.csv` (1/2), `s2.csv` (2/2).
fn two_shards(d: &Dir) {
    umn(d);
    shard(d, "1", "1/2", "s1.csv");
    shard(d, "1", "2/2", "s2.csv");
}

// ---------------------------------------------------------------------------------------------
// The cases

type Setup = Box<dyn Fn(&Dir) + Send + Sync>;

struct BadCase {
    name: &'static str,
    /// Writes the case's input files into its folder.
    setup: Setup,
    /// gaincert's arguments, relative to the case's folder.
    args: Vec<String>,
    /// What stderr must contain: the culprit (file, field, line, flag).
    needles: &'static [&'static str],
    /// Files the run may create: the output of an audit that reaches its rows (a bad input is
    /// a row of its own there, by design). Temporaries never.
    outputs: &'static [&'static str],
}

fn case(
    name: &'static str,
    setup: impl Fn(&Dir) + Send + Sync + 'static,
    args: &[&[&str]],
    needles: &'static [&'static str],
) -> BadCase {
    BadCase {
        name,
        setup: Box::new(setup),
        args: args.iter().flat_map(|a| a.iter().map(|s| s.to_string())).collect(),
        needles,
        outputs: &[],
    }
}

impl BadCase {
    fn outputs(mut self, outputs: &'static [&'static str]) -> Self {
        self.outputs = outputs;
        self
    }
}

const CERTIFY: &[&str] = &["certify", "study.json", "--criterion", "eq19", "--out", "out"];
const SIMULATE: &[&str] = &["simulate", "study.json", "--h0", "0", "--out", "out"];
const REPORT: &[&str] = &[
    "report",
    "study.json",
    "--out",
    "rep",
    "--no-validate",
    "--criterion",
    "eq19",
];
const CHECK: &[&str] = &["check", "--study", "study.json", "--criterion", "eq19"];
const OPTIMIZE: &[&str] = &[
    "optimize",
    "study.json",
    "--certify-h0",
    "0.0005",
    "--no-validate",
    "--out",
    "opt.json",
];
const BOUNDS: &[&str] = &["--kp-min", "50", "--kp-max", "2000"];
const SCAN: &[&str] = &[
    "scan",
    "--robot",
    "robot.json",
    "--gains",
    "gains.json",
    "--task",
    "planar_xy",
    "--out",
    "scan.csv",
];
const SCAN_URDF: &[&str] = &[
    "scan",
    "--robot",
    "arm.urdf",
    "--base",
    "base",
    "--tip",
    "link2",
    "--gains",
    "gains.json",
    "--task",
    "planar_xy",
    "--out",
    "scan.csv",
];
const BOX3: &[&str] = &["--box", "--grid", "3"];
const AUDIT: &[&str] = &[
    "audit",
    "--study",
    "study.json",
    "--criterion",
    "eq19",
    "--initial-samples",
    "64",
    "--tolerance",
    "0.05",
    "--max-samples",
    "4096",
    "--out",
    "audit.csv",
];
const AUDIT_CMD: &[&str] = &["audit", "--study", "study.json", "--criterion", "eq19"];
const OUT: &[&str] = &["--out", "audit.csv"];
const GEN: &[&str] = &["--generate", "4", "--seed", "1"];
const MANIFEST: &[&str] = &["--manifest", "manifest.jsonl"];
const TRAJS: &[&str] = &["--trajectories", "trajs"];
/// What an audit that reaches its rows writes.
const AUDIT_OUT: &[&str] = &["audit.csv", "audit.h0.svg"];

fn cases() -> Vec<BadCase> {
    vec![
        // ---- study JSON -------------------------------------------------------------------
        case(
            "study_json_syntax",
            |d| {
                umn(d);
                let t = d.read("study.json").replacen("\"name\": \"umn\",", "\"name\": \"umn\",,", 1);
                d.write("study.json", t);
            },
            &[CERTIFY],
            &["study.json:3:"],
        ),
        case(
            "study_truncated",
            |d| {
                umn(d);
                let t = d.read("study.json");
                d.write("study.json", &t[..t.len() / 2]);
            },
            &[CERTIFY],
            &["study.json:"],
        ),
        case(
            "study_unknown_top_key",
            |d| study(d, |v| v["colour"] = json!("red")),
            &[CERTIFY],
            &["study.json", "colour"],
        ),
        case(
            "study_unknown_trajectory_key",
            |d| study(d, |v| v["trajectory"]["radius"] = json!(0.5)),
            &[CERTIFY],
            &["study.json", "trajectory", "`radius`"],
        ),
        case(
            "study_unknown_environment_key",
            |d| study(d, |v| v["environment"]["stifness_n_per_m"] = json!(1.0)),
            &[CERTIFY],
            &["study.json", "environment", "stifness_n_per_m"],
        ),
        case(
            "study_unknown_simulation_key",
            |d| study(d, |v| v["simulation"]["step_s"] = json!(1e-4)),
            &[SIMULATE],
            &["study.json", "simulation.step_s"],
        ),
        case(
            "study_unknown_compensator_key",
            |d| study(d, |v| v["compensator"]["h0"] = json!(1e-4)),
            &[CERTIFY],
            &["study.json", "compensator", "`h0`"],
        ),
        case(
            "study_wrong_type_tau_h",
            |d| study(d, |v| v["compensator"]["tau_h_s"] = json!(true)),
            &[CERTIFY],
            &["study.json", "compensator.tau_h_s"],
        ),
        case(
            "study_robot_outside_its_folder",
            |d| study(d, |v| v["robot"]["file"] = json!("../robot.json")),
            &[CERTIFY],
            &["study.json", "robot.file", "--allow-outside-paths"],
        ),
        case(
            "study_gains_absolute_path",
            |d| study(d, |v| v["gains"] = json!("/etc/hostname")),
            &[CERTIFY],
            &["study.json", "`gains`", "--allow-outside-paths"],
        ),
        case(
            "study_trajectory_file_outside_its_folder",
            |d| study(d, |v| v["trajectory"] = json!({"kind": "joint_csv", "path": "sub/../../traj.csv"})),
            &[SIMULATE],
            &["study.json", "trajectory.path", "--allow-outside-paths"],
        ),
        case(
            "study_environment_without_simulation_certify",
            |d| study(d, |v| drop(v.as_object_mut().unwrap().remove("simulation"))),
            &[CERTIFY],
            &["study.json", "`simulation`", "missing"],
        ),
        case(
            "study_simulation_without_environment",
            |d| study(d, |v| drop(v.as_object_mut().unwrap().remove("environment"))),
            &[CHECK, &["--gains", "gains.json"]],
            &["study.json", "`environment`", "missing"],
        ),
        case(
            "study_wrong_schema",
            |d| study(d, |v| v["schema"] = json!("gaincert.study.v9")),
            &[CERTIFY],
            &["study.json", "schema"],
        ),
        case(
            "study_missing_trajectory",
            |d| study(d, |v| drop(v.as_object_mut().unwrap().remove("trajectory"))),
            &[CERTIFY],
            &["study.json", "`trajectory`"],
        ),
        case(
            "study_zero_tau_h",
            |d| study(d, |v| v["compensator"]["tau_h_s"] = json!(0.0)),
            &[CERTIFY],
            &["study.json", "compensator.tau_h_s"],
        ),
        case(
            "study_negative_proposed_h0",
            |d| study(d, |v| v["compensator"]["proposed_h0_m_per_n"] = json!(-1e-4)),
            &[CERTIFY],
            &["study.json", "compensator.proposed_h0_m_per_n"],
        ),
        case(
            "study_infinite_h0",
            |d| {
                umn(d);
                let t = d.read("study.json").replace("\"proposed_h0_m_per_n\": 0.0003", "\"proposed_h0_m_per_n\": 1e999");
                d.write("study.json", t);
            },
            &[CERTIFY],
            &["study.json:", "proposed_h0_m_per_n"],
        ),
        case(
            "study_17_compare_h0",
            |d| study(d, |v| v["compensator"]["compare_h0_m_per_n"] = json!(vec![1e-5; 16])),
            &[CERTIFY],
            &["study.json", "compensator.compare_h0_m_per_n"],
        ),
        case(
            "study_speed_1e-12",
            |d| study(d, |v| v["trajectory"]["speed_m_per_s"] = json!(1e-12)),
            &[CERTIFY],
            &["study.json", "trajectory.speed_m_per_s"],
        ),
        case(
            "study_speed_1e-12_simulate",
            |d| study(d, |v| v["trajectory"]["speed_m_per_s"] = json!(1e-12)),
            &[SIMULATE],
            &["study.json", "trajectory.speed_m_per_s"],
        ),
        case(
            "study_zero_speed",
            |d| study(d, |v| v["trajectory"]["speed_m_per_s"] = json!(0.0)),
            &[CERTIFY],
            &["study.json", "trajectory.speed_m_per_s"],
        ),
        case(
            "study_negative_radius",
            |d| study(d, |v| v["trajectory"]["radius_m"] = json!(-0.5)),
            &[CERTIFY],
            &["study.json", "trajectory.radius_m"],
        ),
        case(
            "study_unreachable_arc",
            |d| study(d, |v| v["trajectory"]["radius_m"] = json!(1.0)),
            &[CERTIFY],
            &["study.json", "trajectory", "reach"],
        ),
        case(
            "study_arc_through_the_base",
            |d| {
                study(d, |v| {
                    v["trajectory"]["center_m"] = json!([0.3, 0.0]);
                    v["trajectory"]["radius_m"] = json!(0.3);
                    v["trajectory"]["start_angle_deg"] = json!(170.0);
                    v["trajectory"]["end_angle_deg"] = json!(190.0);
                })
            },
            &[CERTIFY],
            &["study.json", "field `trajectory`", "joint3"],
        ),
        case(
            "study_arc_at_full_stretch",
            |d| study(d, |v| v["trajectory"]["radius_m"] = json!(0.786)),
            &[CERTIFY],
            &["study.json", "trajectory", "singular"],
        ),
        case(
            "study_line_out_of_reach",
            |d| {
                study(d, |v| {
                    v["trajectory"] = json!({"kind": "line", "start_m": [0.5, 0.0], "end_m": [2.0, 0.0],
                                              "speed_m_per_s": 0.2, "elbow": "negative"})
                })
            },
            &[CERTIFY],
            &["study.json", "field `trajectory`", "reach"],
        ),
        case(
            "study_unknown_trajectory_kind",
            |d| study(d, |v| v["trajectory"]["kind"] = json!("spiral")),
            &[CERTIFY],
            &["study.json", "spiral"],
        ),
        case(
            "study_bad_elbow",
            |d| study(d, |v| v["trajectory"]["elbow"] = json!("sideways")),
            &[CERTIFY],
            &["study.json", "sideways"],
        ),
        case(
            "study_arc_centre_3d",
            |d| study(d, |v| v["trajectory"]["center_m"] = json!([0.0, 0.0, 0.0, 0.0])),
            &[CERTIFY],
            &["study.json", "trajectory.center_m"],
        ),
        case(
            "study_directions_wrong_size",
            |d| study(d, |v| v["compensator"]["directions"] = json!([[1.0, 0.0, 0.0]])),
            &[CERTIFY],
            &["study.json", "compensator.directions"],
        ),
        case(
            "study_zero_direction",
            |d| study(d, |v| v["compensator"]["directions"] = json!([[0.0, 0.0]])),
            &[CERTIFY],
            &["study.json", "compensator.directions"],
        ),
        case(
            "study_unknown_task_space",
            |d| study(d, |v| v["task_space"]["kind"] = json!("planar_xz")),
            &[CERTIFY],
            &["study.json", "planar_xz"],
        ),
        case(
            "study_full_task_without_length",
            |d| study(d, |v| v["task_space"] = json!({"kind": "full"})),
            &[CERTIFY],
            &["study.json", "characteristic_length_m"],
        ),
        case(
            "study_negative_tolerance",
            |d| study(d, |v| v["certificate"]["tolerance"] = json!(-0.1)),
            &[CERTIFY],
            &["study.json", "certificate.tolerance"],
        ),
        case(
            "study_zero_max_samples",
            |d| study(d, |v| v["certificate"]["max_samples"] = json!(0)),
            &[CERTIFY],
            &["study.json", "certificate.max_samples"],
        ),
        case(
            "study_negative_wall_stiffness",
            |d| study(d, |v| v["environment"]["stiffness_n_per_m"] = json!(-80000.0)),
            &[CERTIFY],
            &["study.json", "environment.stiffness_n_per_m"],
        ),
        case(
            "study_negative_friction",
            |d| study(d, |v| v["environment"]["friction_coefficient"] = json!(-0.4)),
            &[CERTIFY],
            &["study.json", "environment.friction_coefficient"],
        ),
        case(
            "study_zero_wall_normal",
            |d| study(d, |v| v["environment"]["wall"]["normal_world"] = json!([0.0, 0.0, 0.0])),
            &[CERTIFY],
            &["study.json", "environment.wall.normal_world"],
        ),
        case(
            "study_crossed_stiffness_range",
            |d| study(d, |v| v["environment"]["stiffness_range_n_per_m"] = json!([90000.0, 70000.0])),
            &[CERTIFY],
            &["study.json", "environment.stiffness_range_n_per_m"],
        ),
        case(
            "study_friction_range_above_2",
            |d| study(d, |v| v["environment"]["friction_coefficient_range"] = json!([0.3, 2.5])),
            &[CERTIFY],
            &["study.json", "environment.friction_coefficient_range"],
        ),
        case(
            "study_environment_without_simulation",
            |d| study(d, |v| drop(v.as_object_mut().unwrap().remove("simulation"))),
            &[&["report", "study.json", "--out", "rep", "--criterion", "eq19"]],
            &["study.json", "simulation"],
        ),
        case(
            "study_integration_step_1e-16",
            |d| study(d, |v| v["simulation"]["integration_step_s"] = json!(1e-16)),
            &[SIMULATE],
            &["study.json", "integration_step_s", "max_rk4_steps"],
        ),
        case(
            "study_period_and_step_1e-9",
            |d| {
                study(d, |v| {
                    v["simulation"]["integration_step_s"] = json!(1e-9);
                    v["simulation"]["controller_period_s"] = json!(1e-9);
                })
            },
            &[SIMULATE],
            &["study.json", "controller_period_s", "max_controller_periods"],
        ),
        case(
            "study_period_not_a_multiple_of_step",
            |d| study(d, |v| v["simulation"]["controller_period_s"] = json!(0.00685)),
            &[SIMULATE],
            &["study.json", "simulation.controller_period_s"],
        ),
        case(
            "study_negative_integration_step",
            |d| study(d, |v| v["simulation"]["integration_step_s"] = json!(-1e-4)),
            &[SIMULATE],
            &["study.json", "simulation.integration_step_s"],
        ),
        case(
            "study_gravity_two_components",
            |d| study(d, |v| v["simulation"]["gravity_world_m_per_s2"] = json!([0.0, 0.0])),
            &[SIMULATE],
            &["study.json", "simulation.gravity_world_m_per_s2"],
        ),
        case(
            "study_negative_sensor_lowpass",
            |d| study(d, |v| v["simulation"]["sensor_lowpass_hz"] = json!(-70.0)),
            &[SIMULATE],
            &["study.json", "simulation.sensor_lowpass_hz"],
        ),
        case(
            "study_torque_delay_not_a_multiple",
            |d| study(d, |v| v["simulation"]["torque_delay_s"] = json!(0.00015)),
            &[SIMULATE],
            &["study.json", "simulation.torque_delay_s"],
        ),
        case(
            "study_missing_robot_file",
            |d| study(d, |v| v["robot"]["file"] = json!("nothing.json")),
            &[CERTIFY],
            &["nothing.json"],
        ),
        case(
            "study_missing_gains_file",
            |d| study(d, |v| v["gains"] = json!("nothing.json")),
            &[CERTIFY],
            &["nothing.json"],
        ),
        case("study_missing", umn, &[&["certify", "none.json", "--out", "out"]], &["none.json"]),
        case(
            "study_is_a_folder",
            |d| {
                umn(d);
                d.mkdir("folder.json");
            },
            &[&["certify", "folder.json", "--out", "out"]],
            &["folder.json"],
        ),
        case(
            "study_not_utf8",
            |d| {
                umn(d);
                let mut t = d.read("study.json").into_bytes();
                t.splice(30..30, [0xff, 0xfe]);
                d.write("study.json", t);
            },
            &[CERTIFY],
            &["study.json"],
        ),
        case(
            "study_dev_zero",
            |d| {
                umn(d);
                d.symlink("/dev/zero", "zero.json");
            },
            &[&["certify", "zero.json", "--out", "out"]],
            &["zero.json", "not a regular file"],
        ),
        case(
            "study_fifo",
            |d| {
                umn(d);
                d.fifo("pipe.json");
            },
            &[&["certify", "pipe.json", "--out", "out"]],
            &["pipe.json", "not a regular file"],
        ),
        case(
            "robot_dev_zero",
            |d| {
                study(d, |v| v["robot"]["file"] = json!("zero.json"));
                d.symlink("/dev/zero", "zero.json");
            },
            &[CERTIFY],
            &["zero.json", "not a regular file"],
        ),
        case(
            "gains_fifo",
            |d| {
                study(d, |v| v["gains"] = json!("pipe.json"));
                d.fifo("pipe.json");
            },
            &[CERTIFY],
            &["pipe.json", "not a regular file"],
        ),
        // ---- robot JSON ---------------------------------------------------------------------
        case(
            "robot_json_syntax",
            |d| {
                umn(d);
                let t = d.read("robot.json").replacen("\"base_link\"", "base_link", 1);
                d.write("robot.json", t);
            },
            &[CERTIFY],
            &["robot.json:"],
        ),
        case(
            "robot_unknown_key",
            |d| {
                umn(d);
                d.edit("robot.json", |v| v["joints"][1]["damping"] = json!(0.1));
            },
            &[CERTIFY],
            &["robot.json", "joints[1]", "damping"],
        ),
        case(
            "robot_zero_axis",
            |d| {
                umn(d);
                d.edit("robot.json", |v| v["joints"][0]["axis"] = json!([0.0, 0.0, 0.0]));
            },
            &[CERTIFY],
            &["robot.json", "joints[0].axis"],
        ),
        case(
            "robot_negative_mass",
            |d| {
                umn(d);
                d.edit("robot.json", |v| v["joints"][0]["link"]["mass_kg"] = json!(-4.0));
            },
            &[CERTIFY],
            &["robot.json", "joints[0].link.mass_kg"],
        ),
        case(
            "robot_negative_inertia",
            |d| {
                umn(d);
                d.edit("robot.json", |v| v["joints"][1]["link"]["inertia_kg_m2"]["izz"] = json!(-0.05));
            },
            &[CERTIFY],
            &["robot.json", "joints[1].link.inertia_kg_m2"],
        ),
        case(
            "robot_unknown_joint_type",
            |d| {
                umn(d);
                d.edit("robot.json", |v| v["joints"][0]["type"] = json!("helical"));
            },
            &[CERTIFY],
            &["robot.json", "helical"],
        ),
        case(
            "robot_duplicate_joint_name",
            |d| {
                umn(d);
                d.edit("robot.json", |v| v["joints"][1]["name"] = json!("joint1"));
            },
            &[CERTIFY],
            &["robot.json", "joint1"],
        ),
        case(
            "robot_crossed_limits",
            |d| {
                umn(d);
                d.edit("robot.json", |v| {
                    v["joints"][1]["limits"] = json!({"lower_rad": 1.0, "upper_rad": -1.0})
                });
            },
            &[CERTIFY],
            &["robot.json", "joints[1].limits"],
        ),
        case(
            "robot_no_joints",
            |d| {
                umn(d);
                d.edit("robot.json", |v| v["joints"] = json!([]));
            },
            &[CERTIFY],
            &["robot.json", "joints"],
        ),
        case(
            "robot_wrong_type_axis",
            |d| {
                umn(d);
                d.edit("robot.json", |v| v["joints"][0]["axis"] = json!("z"));
            },
            &[CERTIFY],
            &["robot.json", "joints[0].axis"],
        ),
        case(
            "robot_base_link_for_json",
            |d| study(d, |v| v["robot"]["base_link"] = json!("base")),
            &[CERTIFY],
            &["study.json", "robot.base_link"],
        ),
        // ---- URDF ---------------------------------------------------------------------------
        case(
            "urdf_xml_syntax",
            |d| urdf_study(d, ARM_URDF.replace("<link name=\"link1\">", "<link name=\"link1\"")),
            &[CERTIFY],
            &["arm.urdf:5:"],
        ),
        case(
            "urdf_duplicate_link",
            |d| urdf_study(d, ARM_URDF.replace("<link name=\"base\"/>", "<link name=\"base\"/>\n  <link name=\"link1\"/>")),
            &[CERTIFY],
            &["arm.urdf", "link1"],
        ),
        case(
            "urdf_duplicate_joint",
            |d| {
                let extra = "  <link name=\"extra\"/>\n  <joint name=\"joint1\" type=\"fixed\">\n    <parent link=\"link2\"/>\n    <child link=\"extra\"/>\n  </joint>\n</robot>";
                urdf_study(d, ARM_URDF.replace("</robot>", extra))
            },
            &[CERTIFY],
            &["arm.urdf", "joint1"],
        ),
        case(
            "urdf_nested_deeper_than_64",
            |d| {
                let deep = format!("<link name=\"base\">{}{}</link>", "<a>".repeat(80), "</a>".repeat(80));
                urdf_study(d, ARM_URDF.replace("<link name=\"base\"/>", &deep))
            },
            &[CERTIFY],
            &["arm.urdf:3:", "64"],
        ),
        case(
            "urdf_missing_tip_link",
            |d| {
                urdf_study(d, ARM_URDF);
                d.edit("study.json", |v| v["robot"]["tip_link"] = json!("link9"));
            },
            &[CERTIFY],
            &["arm.urdf", "link9"],
        ),
        case(
            "urdf_unknown_joint_type",
            |d| urdf_study(d, ARM_URDF.replace("type=\"revolute\"", "type=\"helical\"")),
            &[CERTIFY],
            &["arm.urdf:18:29", "helical"],
        ),
        case(
            "urdf_nan_origin",
            |d| urdf_study(d, ARM_URDF.replace("xyz=\"0.388 0 0\"", "xyz=\"nan 0 0\"")),
            &[CERTIFY],
            &["arm.urdf", "joint3"],
        ),
        case(
            "urdf_negative_mass",
            |d| urdf_study(d, ARM_URDF.replace("<mass value=\"2.7\"/>", "<mass value=\"-2.7\"/>")),
            &[CERTIFY],
            &["arm.urdf", "link2"],
        ),
        case(
            "urdf_tip_offset_two_components",
            |d| {
                urdf_study(d, ARM_URDF);
                d.edit("study.json", |v| v["robot"]["tip_offset_m"] = json!([0.398, 0.0]));
            },
            &[CERTIFY],
            &["study.json", "robot.tip_offset_m"],
        ),
        case(
            "urdf_control_character",
            |d| urdf_study(d, ARM_URDF.replace("name=\"arm\"", "name=\"\u{1}arm\"")),
            &[CERTIFY],
            &["arm.urdf:2:"],
        ),
        case(
            "urdf_not_utf8",
            |d| {
                let mut t = ARM_URDF.as_bytes().to_vec();
                t.insert(ARM_URDF.find("arm\"").unwrap(), 0xff);
                urdf_study(d, t);
            },
            &[CERTIFY],
            &["arm.urdf"],
        ),
        // ---- gains JSON ---------------------------------------------------------------------
        case(
            "gains_json_syntax",
            |d| {
                umn(d);
                d.write("gains.json", "{\"kp\": {\"joint1\": 315.0 \"joint3\": 111.0}, \"kv\": {}}");
            },
            &[CERTIFY],
            &["gains.json:1:"],
        ),
        case(
            "gains_unknown_joint",
            |d| {
                umn(d);
                d.edit("gains.json", |v| v["kp"]["joint2"] = json!(100.0));
            },
            &[CERTIFY],
            &["gains.json", "kp.joint2"],
        ),
        case(
            "gains_missing_joint",
            |d| {
                umn(d);
                d.edit("gains.json", |v| drop(v["kv"].as_object_mut().unwrap().remove("joint3")));
            },
            &[CERTIFY],
            &["gains.json", "kv.joint3"],
        ),
        case(
            "gains_negative",
            |d| {
                umn(d);
                d.edit("gains.json", |v| v["kp"]["joint1"] = json!(-315.0));
            },
            &[CERTIFY],
            &["gains.json", "kp.joint1"],
        ),
        case(
            "gains_zero",
            |d| {
                umn(d);
                d.edit("gains.json", |v| v["kv"]["joint3"] = json!(0.0));
            },
            &[CERTIFY],
            &["gains.json", "kv.joint3"],
        ),
        case(
            "gains_infinite",
            |d| {
                umn(d);
                d.write("gains.json", "{\"kp\": {\"joint1\": 1e400, \"joint3\": 111}, \"kv\": {\"joint1\": 35, \"joint3\": 13.1}}");
            },
            &[CERTIFY],
            &["gains.json:1:", "kp.joint1"],
        ),
        case(
            "gains_unknown_key",
            |d| {
                umn(d);
                d.edit("gains.json", |v| v["ki"] = json!({}));
            },
            &[CERTIFY],
            &["gains.json", "`ki`"],
        ),
        case(
            "gains_wrong_type",
            |d| {
                umn(d);
                d.edit("gains.json", |v| v["kp"]["joint1"] = json!("315"));
            },
            &[CERTIFY],
            &["gains.json", "kp.joint1"],
        ),
        case(
            "check_gains_json_duplicate_key",
            |d| {
                umn(d);
                d.write(
                    "prop.json",
                    "{\"kp\": {\"joint1\": 315.0, \"joint3\": 111.0},\n \"kv\": {\"joint1\": 35.0, \"joint3\": 13.1, \"joint1\": 40.0}}",
                );
            },
            &[CHECK, &["--gains", "prop.json"]],
            &["prop.json:2:", "joint1"],
        ),
        case(
            "study_gains_json_duplicate_key",
            |d| {
                umn(d);
                d.write(
                    "gains.json",
                    "{\"kp\": {\"joint1\": 315.0, \"joint3\": 111.0, \"joint1\": 3150.0},\n \"kv\": {\"joint1\": 35.0, \"joint3\": 13.1}}",
                );
            },
            &[CERTIFY],
            &["gains.json:1:", "kp", "joint1", "twice"],
        ),
        // ---- joint CSV ----------------------------------------------------------------------
        case("csv_empty", |d| csv_study(d, ""), &[CERTIFY], &["traj.csv"]),
        case("csv_header_only", |d| csv_study(d, "t,joint1,joint3\n"), &[CERTIFY], &["traj.csv"]),
        case(
            "csv_non_monotonic_time",
            |d| csv_study(d, "t,joint1,joint3\n0,0.1,-1\n0.5,0.2,-1\n0.4,0.3,-1\n"),
            &[CERTIFY],
            &["traj.csv:4", "`t`"],
        ),
        case(
            "csv_beyond_joint_limits",
            |d| csv_study(d, "t,joint3,joint1\n0,-1.5,0.5\n1,-3.1,0.52\n2,-1.55,0.55\n"),
            &[CERTIFY],
            &["traj.csv:3:", "`joint3`", "limits"],
        ),
        case(
            "ros_yaml_beyond_joint_limits",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("[0.7, -1.2]", "[3.2, -1.2]")),
            &[CERTIFY],
            &["traj.yaml", "points[1].positions[0]", "joint1", "limits"],
        ),
        case(
            "csv_time_1e308",
            |d| csv_study(d, "t,joint1,joint3\n0,0.5,-1.5\n1,0.52,-1.52\n1e308,0.55,-1.55\n"),
            &[CERTIFY],
            &["traj.csv:4", "`t`"],
        ),
        case(
            "csv_times_closer_than_1ns",
            |d| csv_study(d, "t,joint1,joint3\n0,0.5,-1.5\n1,0.52,-1.52\n1.0000000000001,0.55,-1.55\n"),
            &[CERTIFY],
            &["traj.csv:4", "`t`"],
        ),
        case(
            "csv_unknown_joint_column",
            |d| csv_study(d, "t,joint1,joint7\n0,0.1,-1\n1,0.2,-1\n"),
            &[CERTIFY],
            &["traj.csv", "joint7"],
        ),
        case(
            "csv_missing_joint_column",
            |d| csv_study(d, "t,joint1\n0,0.1\n1,0.2\n"),
            &[CERTIFY],
            &["traj.csv", "joint3"],
        ),
        case(
            "csv_ragged_row",
            |d| csv_study(d, "t,joint1,joint3\n0,0.1,-1\n1,0.2\n2,0.3,-1\n"),
            &[CERTIFY],
            &["traj.csv:3"],
        ),
        case(
            "csv_nan_value",
            |d| csv_study(d, "t,joint1,joint3\n0,0.1,-1\n1,NaN,-1\n2,0.3,-1\n"),
            &[CERTIFY],
            &["traj.csv:3", "joint1"],
        ),
        case(
            "csv_not_a_number",
            |d| csv_study(d, "t,joint1,joint3\n0,0.1,-1\n1,abc,-1\n2,0.3,-1\n"),
            &[CERTIFY],
            &["traj.csv:3", "joint1"],
        ),
        case(
            "csv_no_time_column",
            |d| csv_study(d, "joint1,joint3\n0.1,-1\n0.2,-1\n"),
            &[CERTIFY],
            &["traj.csv:1", "`t`"],
        ),
        case(
            "csv_single_row",
            |d| csv_study(d, "t,joint1,joint3\n0,0.1,-1\n"),
            &[CERTIFY],
            &["traj.csv"],
        ),
        case(
            "csv_missing_file",
            |d| study(d, |v| v["trajectory"] = json!({"kind": "joint_csv", "path": "none.csv"})),
            &[CERTIFY],
            &["none.csv"],
        ),
        case(
            "csv_not_utf8",
            |d| csv_study(d, b"t,joint1,joint3\n0,0.1,-1\n1,0.2\xff,-1\n"),
            &[CERTIFY],
            &["traj.csv"],
        ),
        // ---- ROS JointTrajectory YAML / JSON ------------------------------------------------
        case(
            "ros_yaml_syntax",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("[0.7, -1.2]", "[0.7, -1.2")),
            &[CERTIFY],
            &["traj.yaml:"],
        ),
        case(
            "ros_yaml_unknown_key",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("- positions: [0.7, -1.2]", "- positions: [0.7, -1.2]\n  velocity: [0, 0]")),
            &[CERTIFY],
            &["traj.yaml:", "points[1].velocity"],
        ),
        case(
            "ros_yaml_unknown_joint",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("[joint1, joint3]", "[joint1, joint9]")),
            &[CERTIFY],
            &["traj.yaml", "joint_names[1]"],
        ),
        case(
            "ros_yaml_positions_wrong_length",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("[0.7, -1.2]", "[0.7]")),
            &[CERTIFY],
            &["traj.yaml", "points[1].positions"],
        ),
        case(
            "ros_yaml_nan_position",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("[0.7, -1.2]", "[0.7, .nan]")),
            &[CERTIFY],
            &["traj.yaml", "points[1].positions[1]"],
        ),
        case(
            "ros_yaml_non_monotonic_time",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("{sec: 2, nanosec: 0}", "{sec: 0, nanosec: 500000000}")),
            &[CERTIFY],
            &["traj.yaml", "points[2].time_from_start"],
        ),
        case(
            "ros_yaml_nanosec_overflow",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("{sec: 1, nanosec: 0}", "{sec: 1, nanosec: 2000000000}")),
            &[CERTIFY],
            &["traj.yaml", "points[1].time_from_start"],
        ),
        case(
            "ros_yaml_time_beyond_1e6_s",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("{sec: 2, nanosec: 0}", "{sec: 2000000000, nanosec: 0}")),
            &[CERTIFY],
            &["traj.yaml", "points[2].time_from_start", "1e6 s"],
        ),
        case(
            "ros_yaml_no_points",
            |d| ros_study(d, "traj.yaml", "joint_names: [joint1, joint3]\npoints: []\n"),
            &[CERTIFY],
            &["traj.yaml", "points"],
        ),
        case(
            "ros_yaml_wrong_type",
            |d| ros_study(d, "traj.yaml", ROS_YAML.replace("[joint1, joint3]", "joint1")),
            &[CERTIFY],
            &["traj.yaml:1:", "joint_names"],
        ),
        case(
            "ros_yaml_not_utf8",
            |d| {
                let mut t = ROS_YAML.as_bytes().to_vec();
                t.insert(5, 0xff);
                ros_study(d, "traj.yaml", t);
            },
            &[CERTIFY],
            &["traj.yaml"],
        ),
        case(
            "ros_json_syntax",
            |d| ros_study(d, "traj.json", ROS_JSON.replace("\"points\": [", "\"points\" [")),
            &[CERTIFY],
            &["traj.json:3:"],
        ),
        case(
            "ros_json_unknown_key",
            |d| ros_study(d, "traj.json", ROS_JSON.replace("\"joint_names\"", "\"names\": [],\n  \"joint_names\"")),
            &[CERTIFY],
            &["traj.json", "field `names`"],
        ),
        case(
            "ros_json_wrong_type",
            |d| ros_study(d, "traj.json", ROS_JSON.replace("\"sec\": 1,", "\"sec\": \"one\",")),
            &[CERTIFY],
            &["traj.json:", "sec"],
        ),
        case(
            "ros_json_duplicate_joint",
            |d| ros_study(d, "traj.json", ROS_JSON.replace("[\"joint1\", \"joint3\"]", "[\"joint1\", \"joint1\"]")),
            &[CERTIFY],
            &["traj.json", "joint_names"],
        ),
        // ---- simulate -----------------------------------------------------------------------
        case(
            "simulate_without_environment",
            |d| {
                study(d, |v| {
                    let o = v.as_object_mut().unwrap();
                    o.remove("environment");
                    o.remove("simulation");
                })
            },
            &[SIMULATE],
            &["study.json", "environment"],
        ),
        case("simulate_h0_nan", umn, &[&["simulate", "study.json", "--h0", "nan", "--out", "out"]], &["--h0"]),
        case(
            "simulate_h0_negative",
            umn,
            &[&["simulate", "study.json", "--h0", "-1e-4", "--out", "out"]],
            &["--h0"],
        ),
        case(
            "simulate_sliding_at_outside",
            umn,
            &[SIMULATE, &["--start", "sliding", "--sliding-at-s", "99"]],
            &["--sliding-at-s"],
        ),
        case(
            "simulate_sliding_at_negative",
            umn,
            &[SIMULATE, &["--start", "sliding", "--sliding-at-s", "-1"]],
            &["--sliding-at-s"],
        ),
        case("simulate_bad_start", umn, &[SIMULATE, &["--start", "midway"]], &["--start", "midway"]),
        // ---- report -------------------------------------------------------------------------
        case("report_h0_nan", umn, &[REPORT, &["--h0", "nan"]], &["--h0"]),
        case("report_17_h0", umn, &[REPORT, &["--h0"], &["1e-4"; 17]], &["--h0", "16"]),
        case(
            "report_16_compare_h0",
            |d| study(d, |v| v["compensator"]["compare_h0_m_per_n"] = json!(vec![1e-5; 16])),
            &[REPORT],
            &["study.json", "compensator.compare_h0_m_per_n"],
        ),
        case(
            "report_paper_without_reference",
            |d| {
                umn(d);
                d.edit("study.json", |v| drop(v.as_object_mut().unwrap().remove("reference")));
            },
            &[REPORT, &["--paper"]],
            &["--paper", "reference"],
        ),
        case(
            "report_bad_gains",
            |d| {
                umn(d);
                d.edit("gains.json", |v| v["kp"]["joint1"] = json!(-1.0));
            },
            &[REPORT],
            &["gains.json", "kp.joint1"],
        ),
        // ---- certify flags ------------------------------------------------------------------
        case("certify_h0_nan", umn, &[CERTIFY, &["--h0", "nan"]], &["--h0"]),
        case("certify_h0_negative", umn, &[CERTIFY, &["--h0", "-1e-4"]], &["--h0"]),
        case("certify_h0_not_a_number", umn, &[CERTIFY, &["--h0", "0.3mN"]], &["--h0", "0.3mN"]),
        case("certify_17_h0", umn, &[CERTIFY, &["--h0"], &["1e-4"; 17]], &["--h0", "16"]),
        case(
            "certify_unknown_criterion",
            umn,
            &[&["certify", "study.json", "--out", "out", "--criterion", "eq20"]],
            &["--criterion", "eq20"],
        ),
        case(
            "certify_sampled_without_simulation",
            |d| {
                study(d, |v| {
                    let o = v.as_object_mut().unwrap();
                    o.remove("environment");
                    o.remove("simulation");
                })
            },
            &[&["certify", "study.json", "--out", "out", "--criterion", "sampled"]],
            &["study.json", "environment"],
        ),
        // ---- check --------------------------------------------------------------------------
        case(
            "check_gains_unknown_joint",
            |d| {
                umn(d);
                d.write("prop.json", "{\"kp\": {\"joint1\": 315, \"joint3\": 111, \"joint5\": 1}, \"kv\": {\"joint1\": 35, \"joint3\": 13.1}}");
            },
            &[CHECK, &["--gains", "prop.json"]],
            &["prop.json", "joint5"],
        ),
        case(
            "check_ros2_missing_controller",
            |d| ros2_gains(d, CONTROLLERS_YAML),
            &[CHECK, &["--gains", "prop.yaml", "--controller", "arm_controller"]],
            &["prop.yaml", "arm_controller"],
        ),
        case(
            "check_ros2_no_gains_block",
            |d| ros2_gains(d, "umn_controller:\n  ros__parameters:\n    joints: [joint1, joint3]\n"),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml", "gains"],
        ),
        case(
            "check_ros2_yaml_syntax",
            |d| ros2_gains(d, CONTROLLERS_YAML.replace("d: 35.0}", "d: 35.0]")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:11:"],
        ),
        case(
            "check_ros2_unknown_key",
            |d| ros2_gains(d, CONTROLLERS_YAML.replace("d: 35.0}", "d: 35.0, kd: 1.0}")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:11:", "kd"],
        ),
        case(
            "check_ros2_duplicate_key",
            |d| ros2_gains(d, format!("{CONTROLLERS_YAML}      joint1: {{p: 380.0, d: 38.4}}\n")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:13:", "joint1", "each key may appear once"],
        ),
        case(
            "check_ros2_nan_gain",
            |d| ros2_gains(d, CONTROLLERS_YAML.replace("p: 315.0", "p: .nan")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:11:", "joint1"],
        ),
        case(
            "check_ros2_negative_gain",
            |d| ros2_gains(d, CONTROLLERS_YAML.replace("p: 111.0", "p: -111.0")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:12:", "joint3"],
        ),
        case(
            "check_ros2_missing_p",
            |d| ros2_gains(d, CONTROLLERS_YAML.replace("p: 111.0, ", "")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:12:", "joint3"],
        ),
        case(
            "check_ros2_joint_not_in_joints",
            |d| ros2_gains(d, CONTROLLERS_YAML.replace("joints: [joint1, joint3]", "joints: [joint1]")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:12:", "joint3"],
        ),
        case(
            "check_ros2_velocity_interface",
            |d| ros2_gains(d, CONTROLLERS_YAML.replace("[effort]", "[velocity]")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:9:", "command_interfaces"],
        ),
        case(
            "check_ros2_wrong_type",
            |d| ros2_gains(d, CONTROLLERS_YAML.replace("p: 315.0", "p: [315.0]")),
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml:11:", "joint1"],
        ),
        case(
            "check_ros2_not_utf8",
            |d| {
                let mut t = CONTROLLERS_YAML.as_bytes().to_vec();
                t.insert(20, 0xff);
                ros2_gains(d, t);
            },
            &[CHECK, &["--gains", "prop.yaml"]],
            &["prop.yaml"],
        ),
        case(
            "check_gain_file_unknown_extension",
            |d| {
                umn(d);
                d.write("gains.txt", d.read("gains.json"));
            },
            &[CHECK, &["--gains", "gains.txt"]],
            &["gains.txt"],
        ),
        case(
            "check_baseline_syntax",
            |d| {
                umn(d);
                d.write("baseline.json", "{\"schema\": \"gaincert.certificate.v1\",\n \"h0\": }\n");
            },
            &[CHECK, &["--gains", "gains.json", "--baseline", "baseline.json"]],
            &["baseline.json:2:"],
        ),
        case(
            "check_baseline_not_a_certificate",
            |d| {
                umn(d);
                d.write("baseline.json", "{\"schema\": \"gaincert.study.v1\"}\n");
            },
            &[CHECK, &["--gains", "gains.json", "--baseline", "baseline.json"]],
            &["baseline.json", "schema"],
        ),
        case(
            "check_baseline_missing",
            umn,
            &[CHECK, &["--gains", "gains.json", "--baseline", "none.json"]],
            &["none.json"],
        ),
        case("check_margin_negative", umn, &[CHECK, &["--gains", "gains.json", "--margin", "-2"]], &["--margin"]),
        case("check_h0_negative", umn, &[CHECK, &["--gains", "gains.json", "--h0", "-1e-4"]], &["--h0"]),
        case(
            "check_max_regression_negative",
            |d| {
                umn(d);
                d.gaincert_stdout(&["certify", "study.json", "--criterion", "eq19", "--json", "--out", "base"], "baseline.json");
                std::fs::remove_dir_all(d.p("base")).unwrap();
            },
            &[CHECK, &["--gains", "gains.json", "--baseline", "baseline.json", "--max-regression", "-1"]],
            &["--max-regression"],
        ),
        case(
            "check_min_singular_margin_nan",
            umn,
            &[CHECK, &["--gains", "gains.json", "--min-singular-margin", "nan"]],
            &["--min-singular-margin"],
        ),
        case("check_unknown_format", umn, &[CHECK, &["--gains", "gains.json", "--format", "xml"]], &["--format", "xml"]),
        case(
            "check_validate_without_simulation",
            |d| {
                study(d, |v| {
                    let o = v.as_object_mut().unwrap();
                    o.remove("environment");
                    o.remove("simulation");
                })
            },
            &[CHECK, &["--gains", "gains.json", "--validate"]],
            &["study.json", "environment"],
        ),
        // ---- optimize -----------------------------------------------------------------------
        case(
            "optimize_certify_h0_zero",
            umn,
            &[&["optimize", "study.json", "--certify-h0", "0", "--kp-min", "50", "--kp-max", "2000", "--out", "opt.json"]],
            &["--certify-h0"],
        ),
        case(
            "optimize_certify_h0_negative",
            umn,
            &[&["optimize", "study.json", "--certify-h0", "-1e-4", "--kp-min", "50", "--kp-max", "2000", "--out", "opt.json"]],
            &["--certify-h0"],
        ),
        case(
            "optimize_crossed_bounds",
            umn,
            &[OPTIMIZE, &["--kp-min", "3000", "--kp-max", "2000"]],
            &["joint1", "Kp_min = 3000 > Kp_max = 2000"],
        ),
                case(
            "optimize_unknown_joint_bound",
            umn,
            &[OPTIMIZE, &["--kp-min", "50,joint9=80", "--kp-max", "2000"]],
            &["--kp-min", "joint9"],
        ),
        case(
            "optimize_kp_min_zero",
            umn,
            &[OPTIMIZE, &["--kp-min", "0", "--kp-max", "2000"]],
            &["--kp-min: expected a finite gain > 0"],
        ),
        case(
            "optimize_target_indefinite",
            umn,
            &[OPTIMIZE, BOUNDS, &["--objective", "target", "--target-compliance", "-1e-3,1e-3"]],
            &["--target-compliance", "semi-definite"],
        ),
        case("optimize_margin_negative", umn, &[OPTIMIZE, BOUNDS, &["--margin", "-2"]], &["--margin"]),
        case(
            "optimize_target_wrong_size",
            umn,
            &[OPTIMIZE, BOUNDS, &["--objective", "target", "--target-compliance", "1e-3,1e-3,1e-3"]],
            &["--target-compliance"],
        ),
        case(
            "optimize_target_missing",
            umn,
            &[OPTIMIZE, BOUNDS, &["--objective", "target"]],
            &["--target-compliance"],
        ),
        case("optimize_unknown_objective", umn, &[OPTIMIZE, BOUNDS, &["--objective", "cheapest"]], &["--objective", "cheapest"]),
        // ---- scan ---------------------------------------------------------------------------
        case("scan_grid_1e6", umn, &[SCAN, &["--box", "--grid", "1000000"]], &["--grid", "--max-rows"]),
        case("scan_grid_negative", umn, &[SCAN, &["--box", "--grid", "-1"]], &["'-1'", "--grid"]),
        case("scan_max_rows_negative", umn, &[SCAN, BOX3, &["--max-rows", "-1"]], &["'-1'", "--max-rows"]),
        case("scan_grid_0", umn, &[SCAN, &["--box", "--grid", "0"]], &["--grid"]),
        case("scan_random_0", umn, &[SCAN, &["--box", "--random", "0", "--seed", "1"]], &["--random"]),
        case("scan_random_without_seed", umn, &[SCAN, &["--box", "--random", "5"]], &["--seed"]),
        case("scan_max_rows_without_value", umn, &[SCAN, BOX3, &["--max-rows"]], &["--max-rows"]),
        case("scan_max_rows_0", umn, &[SCAN, BOX3, &["--max-rows", "0"]], &["--max-rows"]),
        case("scan_bound_tolerance_negative", umn, &[SCAN, &["--box", "--bound", "--tolerance", "-1"]], &["--tolerance"]),
        case(
            "scan_tip_offset_nan",
            |d| {
                umn(d);
                d.write("arm.urdf", ARM_URDF);
            },
            &[SCAN_URDF, BOX3, &["--tip-offset-m", "0.398,nan,0"]],
            &["--tip-offset-m"],
        ),
        case(
            "scan_tip_offset_two_components",
            |d| {
                umn(d);
                d.write("arm.urdf", ARM_URDF);
            },
            &[SCAN_URDF, BOX3, &["--tip-offset-m", "0.398,0"]],
            &["--tip-offset-m"],
        ),
        case(
            "scan_urdf_unknown_tip",
            |d| {
                umn(d);
                d.write("arm.urdf", ARM_URDF);
            },
            &[&["scan", "--robot", "arm.urdf", "--base", "base", "--tip", "hand", "--gains", "gains.json", "--out", "scan.csv"], BOX3],
            &["arm.urdf", "hand"],
        ),
        case(
            "scan_task_full_without_length",
            umn,
            &[&["scan", "--robot", "robot.json", "--gains", "gains.json", "--task", "full", "--out", "scan.csv"], BOX3],
            &["--characteristic-length-m"],
        ),
        case(
            "scan_negative_characteristic_length",
            umn,
            &[
                &["scan", "--robot", "robot.json", "--gains", "gains.json", "--task", "full", "--out", "scan.csv"],
                &["--characteristic-length-m", "-1"],
                BOX3,
            ],
            &["--characteristic-length-m"],
        ),
        case(
            "scan_unknown_task",
            umn,
            &[&["scan", "--robot", "robot.json", "--gains", "gains.json", "--task", "cylindrical", "--out", "scan.csv"], BOX3],
            &["--task", "cylindrical"],
        ),
        case(
            "scan_bad_out_extension",
            umn,
            &[&["scan", "--robot", "robot.json", "--gains", "gains.json", "--task", "planar_xy", "--out", "scan.txt"], BOX3],
            &["scan.txt"],
        ),
        case(
            "scan_configs_csv_syntax",
            |d| {
                umn(d);
                d.write("q.csv", "joint1,joint3\n0.1,-1\n0.2\n");
            },
            &[SCAN, &["--configs", "q.csv"]],
            &["q.csv:3"],
        ),
        case(
            "scan_configs_unknown_joint",
            |d| {
                umn(d);
                d.write("q.csv", "joint1,elbow\n0.1,-1\n");
            },
            &[SCAN, &["--configs", "q.csv"]],
            &["q.csv:1:", "elbow"],
        ),
        case(
            "scan_configs_nan",
            |d| {
                umn(d);
                d.write("q.csv", "joint1,joint3\n0.1,-1\nnan,-1\n");
            },
            &[SCAN, &["--configs", "q.csv"]],
            &["q.csv:3", "joint1"],
        ),
        case(
            "scan_configs_empty",
            |d| {
                umn(d);
                d.write("q.csv", "");
            },
            &[SCAN, &["--configs", "q.csv"]],
            &["q.csv"],
        ),
        case(
            "scan_configs_header_only",
            |d| {
                umn(d);
                d.write("q.csv", "joint1,joint3\n");
            },
            &[SCAN, &["--configs", "q.csv"]],
            &["q.csv"],
        ),
        case(
            "scan_gains_unknown_joint",
            |d| {
                umn(d);
                d.edit("gains.json", |v| v["kv"]["joint4"] = json!(1.0));
            },
            &[SCAN, BOX3],
            &["gains.json", "kv.joint4"],
        ),
        case("scan_missing_robot", umn, &[&["scan", "--robot", "none.json", "--gains", "gains.json", "--out", "scan.csv"], BOX3], &["none.json"]),
        case("scan_no_mode", umn, &[SCAN, &["--box"]], &["--box", "--grid"]),
        // ---- audit --------------------------------------------------------------------------
        case(
            "audit_manifest_parent_path",
            |d| {
                umn(d);
                d.write("manifest.jsonl", "{\"id\": \"escape\", \"file\": \"../../../etc/passwd\"}\n");
            },
            &[AUDIT, MANIFEST],
            &["manifest.jsonl:1", "--allow-outside-paths"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_manifest_spec_parent_path",
            |d| {
                umn(d);
                d.write(
                    "manifest.jsonl",
                    "{\"id\": \"up\", \"trajectory\": {\"kind\": \"joint_csv\", \"path\": \"../traj.csv\"}}\n",
                );
            },
            &[AUDIT, MANIFEST],
            &["manifest.jsonl", "path", "--allow-outside-paths"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_manifest_absolute_path",
            |d| {
                umn(d);
                d.write("manifest.jsonl", "{\"id\": \"abs\", \"file\": \"/etc/hostname\"}\n");
            },
            &[AUDIT, MANIFEST],
            &["manifest.jsonl:1", "--allow-outside-paths"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_manifest_not_json",
            |d| {
                umn(d);
                d.write("manifest.jsonl", "not json at all\n");
            },
            &[AUDIT, MANIFEST],
            &["manifest.jsonl:1:"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_manifest_unknown_key",
            |d| {
                umn(d);
                d.write(
                    "manifest.jsonl",
                    "{\"id\": \"typo\", \"trajectory\": {\"kind\": \"arc\", \"centre_m\": [0.0, 0.0], \"radius_m\": 0.5, \"start_angle_deg\": 0, \"end_angle_deg\": 10, \"speed_m_per_s\": 0.1, \"elbow\": \"negative\"}}\n",
                );
            },
            &[AUDIT, MANIFEST],
            &["manifest.jsonl:1:", "centre_m"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_manifest_duplicate_id",
            |d| {
                umn(d);
                d.write("traj.csv", TRAJ_CSV);
                d.write("manifest.jsonl", "{\"id\": \"a\", \"file\": \"traj.csv\"}\n{\"id\": \"a\", \"file\": \"traj.csv\"}\n");
            },
            &[AUDIT, MANIFEST],
            &["manifest.jsonl:2", "`id`"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_manifest_missing_id",
            |d| {
                umn(d);
                d.write("traj.csv", TRAJ_CSV);
                d.write("manifest.jsonl", "{\"file\": \"traj.csv\"}\n");
            },
            &[AUDIT, MANIFEST],
            &["manifest.jsonl:1", "id"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_manifest_bad_file",
            |d| {
                umn(d);
                d.write("t/nan.csv", "t,joint1,joint3\n0,0.1,-1\n1,nan,-1\n");
                d.write("manifest.jsonl", "{\"id\": \"n\", \"file\": \"t/nan.csv\"}\n");
            },
            &[AUDIT, MANIFEST],
            &["nan.csv:3", "joint1"],
        )
        .outputs(AUDIT_OUT),
        case("audit_manifest_missing", umn, &[AUDIT, MANIFEST], &["manifest.jsonl"]),
        case(
            "audit_trajectories_bad_files",
            |d| {
                umn(d);
                d.write("trajs/good.csv", TRAJ_CSV);
                d.write("trajs/bad/nan.csv", "t,joint1,joint3\n0,0.1,-1\n1,nan,-1\n");
                d.write("trajs/notes.txt", "not a trajectory\n");
            },
            &[AUDIT, TRAJS],
            &["nan.csv:3", "joint1", "notes.txt"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_trajectories_dangling_symlink",
            |d| {
                umn(d);
                d.write("trajs/good.csv", TRAJ_CSV);
                d.symlink("nowhere.csv", "trajs/dangling.csv");
            },
            &[AUDIT, TRAJS],
            &["dangling.csv"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_trajectories_symlink_loop",
            |d| {
                umn(d);
                d.write("trajs/good.csv", TRAJ_CSV);
                d.symlink("loop.csv", "trajs/loop.csv");
            },
            &[AUDIT, TRAJS],
            &["loop.csv"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_trajectories_fifo",
            |d| {
                umn(d);
                d.write("trajs/good.csv", TRAJ_CSV);
                d.fifo("trajs/pipe.csv");
            },
            &[AUDIT, TRAJS],
            &["pipe.csv", "not a regular file"],
        )
        .outputs(AUDIT_OUT),
        case(
            "audit_trajectories_ros_yaml_syntax",
            |d| {
                umn(d);
                d.write("trajs/r.yaml", ROS_YAML.replace("[0.7, -1.2]", "[0.7, -1.2"));
            },
            &[AUDIT, TRAJS],
            &["r.yaml:"],
        )
        .outputs(AUDIT_OUT),
        case("audit_trajectories_missing_folder", umn, &[AUDIT, TRAJS], &["trajs"]),
        case(
            "audit_out_inside_trajectories",
            |d| {
                umn(d);
                d.write("trajs/good.csv", TRAJ_CSV);
            },
            &[AUDIT_CMD, FAST, TRAJS, &["--out", "trajs/audit.csv"]],
            &["--out", "trajs"],
        ),
        case(
            "audit_out_exists",
            |d| {
                umn(d);
                d.write("audit.csv", "precious\n");
            },
            &[AUDIT, GEN],
            &["audit.csv", "--resume"],
        ),
        case(
            "audit_resume_different_h0",
            |d| {
                umn(d);
                let mut a = AUDIT.to_vec();
                a.extend_from_slice(GEN);
                d.gaincert(&a);
            },
            &[AUDIT, GEN, &["--resume", "--h0", "0.0002"]],
            &["audit.csv", "h0_m_per_n"],
        ),
        case(
            "audit_resume_different_seed",
            |d| {
                umn(d);
                let mut a = AUDIT.to_vec();
                a.extend_from_slice(GEN);
                d.gaincert(&a);
            },
            &[AUDIT, &["--generate", "4", "--seed", "2", "--resume"]],
            &["audit.csv", "seed"],
        ),
        case(
            "audit_resume_not_an_audit",
            |d| {
                umn(d);
                d.write("audit.csv", "t,joint1,joint3\n0,0,0\n");
            },
            &[AUDIT, GEN, &["--resume"]],
            &["audit.csv"],
        ),
        case("audit_shard_3_of_2", umn, &[AUDIT, GEN, &["--shard", "3/2"]], &["--shard", "3/2"]),
        case("audit_shard_0_of_2", umn, &[AUDIT, GEN, &["--shard", "0/2"]], &["--shard", "0/2"]),
        case("audit_shard_malformed", umn, &[AUDIT, GEN, &["--shard", "2"]], &["--shard"]),
        case("audit_jobs_0", umn, &[AUDIT, GEN, &["--jobs", "0"]], &["--jobs"]),
        case("audit_jobs_negative", umn, &[AUDIT, GEN, &["--jobs", "-1"]], &["'-1'", "--jobs"]),
        case("audit_generate_negative", umn, &[AUDIT, &["--generate", "-1", "--seed", "1"]], &["'-1'", "--generate"]),
        case("merge_worst_negative", two_shards, &[&["merge", "s1.csv", "s2.csv", "--out", "m.csv", "--worst", "-1"]], &["'-1'", "--worst"]),
        case("audit_tolerance_negative", umn, &[AUDIT_CMD, GEN, OUT, &["--tolerance", "-1"]], &["--tolerance"]),
        case("audit_h0_negative", umn, &[AUDIT, GEN, &["--h0", "-1e-4"]], &["--h0"]),
        case("audit_initial_samples_0", umn, &[AUDIT_CMD, GEN, OUT, &["--initial-samples", "0"]], &["--initial-samples"]),
        case("audit_max_samples_0", umn, &[AUDIT_CMD, GEN, OUT, &["--max-samples", "0"]], &["--max-samples"]),
        case("audit_generate_without_seed", umn, &[AUDIT, &["--generate", "4"]], &["--seed"]),
        // Rows are kept in memory until the summary: past the row limit an audit is refused
        // before it starts, and told to run in shards.
        case("audit_rows_over_the_limit", umn, &[AUDIT, &["--generate", "600000", "--seed", "1"]], &["--generate", "600000", "--shard"]),
        case("audit_generate_over_the_limit", umn, &[AUDIT, &["--generate", "2000000", "--seed", "1"]], &["--generate", "1000000"]),
        case("audit_two_sources", umn, &[AUDIT, GEN, MANIFEST], &["--generate", "--manifest"]),
        case("audit_bad_out_extension", umn, &[AUDIT_CMD, FAST, GEN, &["--out", "audit.txt"]], &["audit.txt"]),
        case(
            "audit_sampled_without_simulation",
            |d| {
                study(d, |v| {
                    let o = v.as_object_mut().unwrap();
                    o.remove("environment");
                    o.remove("simulation");
                    o.remove("sweep");
                })
            },
            &[
                &["audit", "--study", "study.json", "--criterion", "sampled", "--out", "audit.csv"],
                GEN,
            ],
            &["study.json", "--criterion", "sampled"],
        ),
        case(
            "audit_bad_study",
            |d| study(d, |v| v["colour"] = json!(1)),
            &[AUDIT, GEN],
            &["study.json", "colour"],
        ),
        // ---- merge --------------------------------------------------------------------------
        case(
            "merge_out_exists",
            |d| {
                two_shards(d);
                d.write("merged.csv", "precious\n");
            },
            &[&["merge", "s1.csv", "s2.csv", "--out", "merged.csv"]],
            &["merged.csv"],
        ),
        case(
            "merge_out_is_an_input",
            two_shards,
            &[&["merge", "s1.csv", "s2.csv", "--out", "s1.csv"]],
            &["s1.csv"],
        ),
        case(
            "merge_different_audits",
            |d| {
                umn(d);
                shard(d, "1", "1/2", "s1.csv");
                shard(d, "2", "2/2", "s2.csv");
            },
            &[&["merge", "s1.csv", "s2.csv", "--out", "merged.csv"]],
            &["s2.csv", "seed"],
        ),
        case(
            "merge_missing_shard",
            |d| {
                umn(d);
                shard(d, "1", "1/2", "s1.csv");
            },
            &[&["merge", "s1.csv", "--out", "merged.csv"]],
            &["missing shard 2/2"],
        ),
        case(
            "merge_garbage_input",
            |d| {
                two_shards(d);
                d.write("s3.csv", "hello,world\n");
            },
            &[&["merge", "s1.csv", "s2.csv", "s3.csv", "--out", "merged.csv"]],
            &["s3.csv:1"],
        ),
        case(
            "merge_missing_input",
            two_shards,
            &[&["merge", "s1.csv", "none.csv", "--out", "merged.csv"]],
            &["none.csv"],
        ),
        case(
            "merge_mixed_formats",
            |d| {
                umn(d);
                shard(d, "1", "1/2", "s1.csv");
                shard(d, "1", "2/2", "s2.jsonl");
            },
            &[&["merge", "s1.csv", "s2.jsonl", "--out", "merged.csv"]],
            &["s2.jsonl"],
        ),
        case(
            "merge_torn_row",
            |d| {
                two_shards(d);
                let mut t = d.read("s2.csv");
                t.push_str("gen-0000009,pa");
                d.write("s2.csv", t);
            },
            &[&["merge", "s1.csv", "s2.csv", "--out", "merged.csv"]],
            &["s2.csv", "--resume"],
        ),
        case(
            "merge_conflicting_duplicate",
            |d| {
                two_shards(d);
                d.write("s1b.csv", d.read("s1.csv").replace(",fail,", ",pass,"));
            },
            &[&["merge", "s1.csv", "s1b.csv", "s2.csv", "--out", "merged.csv"]],
            &["s1b.csv", "gen-0000000"],
        ),
        case(
            "merge_bad_out_extension",
            two_shards,
            &[&["merge", "s1.csv", "s2.csv", "--out", "merged.txt"]],
            &["merged.txt"],
        ),
        case(
            "merge_dev_zero",
            |d| {
                two_shards(d);
                d.symlink("/dev/zero", "z.csv");
            },
            &[&["merge", "s1.csv", "z.csv", "--out", "merged.csv"]],
            &["z.csv", "not a regular file"],
        ),
        case(
            "merge_max_input_mb_0",
            two_shards,
            &[&["merge", "s1.csv", "s2.csv", "--out", "merged.csv", "--max-input-mb", "0"]],
            &["--max-input-mb"],
        ),
        case(
            "audit_resume_max_input_mb_0",
            |d| {
                umn(d);
                let mut a = AUDIT.to_vec();
                a.extend_from_slice(GEN);
                d.gaincert(&a);
            },
            &[AUDIT, GEN, &["--resume", "--max-input-mb", "0"]],
            &["--max-input-mb"],
        ),
        case(
            "optimize_missing_study",
            umn,
            &[&["optimize", "none.json", "--certify-h0", "0.0005", "--out", "opt.json"], BOUNDS],
            &["none.json"],
        ),
        // ---- corpus -------------------------------------------------------------------------
        case("corpus_count_negative", |_| {}, &[&["corpus", "--count", "-1", "--out", "corpus"]], &["'-1'", "--count"]),
        case("corpus_only_negative", |_| {}, &[&["corpus", "--only", "-1", "--out", "corpus"]], &["'-1'", "--only"]),
        case("corpus_count_0", |_| {}, &[&["corpus", "--count", "0", "--out", "corpus"]], &["--count"]),
        case("corpus_count_too_large", |_| {}, &[&["corpus", "--count", "10001", "--out", "corpus"]], &["--count"]),
        case("corpus_only_not_a_number", |_| {}, &[&["corpus", "--only", "1,x", "--out", "corpus"]], &["--only"]),
        case("corpus_without_out", |_| {}, &[&["corpus", "--count", "1"]], &["--out"]),
        // ---- the command line ---------------------------------------------------------------
        case("unknown_subcommand", |_| {}, &[&["certfy", "study.json"]], &["certfy"]),
        case("unknown_flag", umn, &[CERTIFY, &["--bogus"]], &["--bogus"]),
        case("certify_without_study", |_| {}, &[&["certify"]], &["STUDY"]),
        case("simulate_without_h0", umn, &[&["simulate", "study.json", "--out", "out"]], &["--h0"]),
        case("check_without_gains", umn, &[CHECK], &["--gains"]),
        case("no_subcommand", |_| {}, &[&[]], &["Usage"]),
    ]
}

// ---------------------------------------------------------------------------------------------
// The runner

/// What a folder holds: every entry by relative path, files with their length and hash.
#[derive(PartialEq, Eq, Debug)]
enum Entry {
    File(u64, u64),
    Dir,
    Symlink(PathBuf),
    Other,
}

fn snapshot(root: &Path) -> BTreeMap<PathBuf, Entry> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Entry>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            let rel = p.strip_prefix(root).unwrap().to_owned();
            let m = std::fs::symlink_metadata(&p).unwrap();
            let entry = if m.file_type().is_symlink() {
                Entry::Symlink(std::fs::read_link(&p).unwrap())
            } else if m.is_dir() {
                walk(root, &p, out);
                Entry::Dir
            } else if m.is_file() {
                let mut h = DefaultHasher::new();
                // Hash what a case could have changed; a huge file (a runaway output) by length.
                if m.len() <= 64 << 20 {
                    let mut bytes = Vec::new();
                    std::fs::File::open(&p).unwrap().read_to_end(&mut bytes).unwrap();
                    h.write(&bytes);
                }
                Entry::File(m.len(), h.finish())
            } else {
                Entry::Other
            };
            out.insert(rel, entry);
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

/// Runs one case; returns what went wrong, if anything.
fn run_case(c: &BadCase, show: bool) -> Result<(), String> {
    let tmp = tempfile::tempdir().unwrap();
    let work = tmp.path().join("work");
    std::fs::create_dir(&work).unwrap();
    let dir = Dir { path: work.clone() };
    (c.setup)(&dir);
    let before = snapshot(&work);
    let stdout_path = tmp.path().join("stdout");
    let stderr_path = tmp.path().join("stderr");
    let command = format!("gaincert {}", c.args.join(" "));
    let mut child = Command::new(BIN)
        .args(&c.args)
        .current_dir(&work)
        .env("CI", "1")
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&stdout_path).unwrap())
        .stderr(std::fs::File::create(&stderr_path).unwrap())
        .spawn()
        .map_err(|e| format!("{command}: cannot start: {e}"))?;
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > DEADLINE {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("{command}\n    no exit within {DEADLINE:?}: killed"));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let elapsed = start.elapsed();
    let stderr = String::from_utf8_lossy(&std::fs::read(&stderr_path).unwrap()).into_owned();
    let stdout = String::from_utf8_lossy(&std::fs::read(&stdout_path).unwrap()).into_owned();
    if show {
        eprintln!(
            "=== {} ({:.2} s): {command}\n  status {status}\n  stderr: {}\n  stdout: {}",
            c.name,
            elapsed.as_secs_f64(),
            stderr.trim_end().replace('\n', "\n          "),
            stdout
                .chars()
                .take(300)
                .collect::<String>()
                .trim_end()
                .replace('\n', "\n          "),
        );
    }
    let mut problems = Vec::new();
    if let Some(sig) = status.signal() {
        problems.push(format!("killed by signal {sig}"));
    } else if status.code() != Some(2) {
        problems.push(format!("exit code {:?}, expected 2", status.code()));
    }
    if stderr.contains("panicked") {
        problems.push("stderr reports a panic".to_owned());
    }
    for n in c.needles {
        if !stderr.contains(n) {
            problems.push(format!("stderr does not name {n:?}"));
        }
    }
    let after = snapshot(&work);
    for (p, e) in &after {
        let name = p.to_string_lossy();
        if name.contains(".gaincert-tmp-") {
            problems.push(format!("temporary file left behind: {name}"));
        } else if before.get(p) != Some(e) && !c.outputs.contains(&name.as_ref()) {
            let what = if before.contains_key(p) {
                "modified"
            } else {
                "left behind"
            };
            problems.push(format!("{what}: {name} ({e:?})"));
        }
    }
    for p in before.keys().filter(|p| !after.contains_key(*p)) {
        problems.push(format!("removed: {}", p.display()));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{command}\n    {}\n    exit status: {status}\n    stderr: {}",
            problems.join("\n    "),
            stderr.trim_end().replace('\n', "\n            ")
        ))
    }
}

#[test]
fn every_bad_input_exits_2_naming_the_culprit_and_leaves_nothing_behind() {
    let all = cases();
    assert!(all.len() >= 90, "the catalogue has {} cases, fewer than 90", all.len());
    let mut names = BTreeSet::new();
    for c in &all {
        assert!(names.insert(c.name), "case name {} is used twice", c.name);
    }
    let show = std::env::var_os("GAINCERT_BAD_INPUT_SHOW").is_some();
    let only: Option<Vec<String>> = std::env::var("GAINCERT_BAD_INPUT_ONLY")
        .ok()
        .map(|s| s.split(',').map(str::to_owned).collect());
    let selected: Vec<&BadCase> = all
        .iter()
        .filter(|c| only.as_ref().is_none_or(|o| o.iter().any(|n| n == c.name)))
        .collect();
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..THREADS {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(c) = selected.get(i) else { break };
                    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_case(c, show)))
                        .unwrap_or_else(|_| Err("the test's own setup or checks panicked (see above)".to_owned()));
                    if let Err(e) = outcome {
                        failures.lock().unwrap().push(format!("{}: {e}", c.name));
                    }
                }
            });
        }
    });
    let mut failures = failures.into_inner().unwrap();
    failures.sort();
    assert!(
        failures.is_empty(),
        "{} of {} bad inputs misbehaved:\n\n{}",
        failures.len(),
        selected.len(),
        failures.join("\n\n")
    );
}
